"""The simulator's console script (setup.py), lazy as the car's nodes' are (qpicar_ros/cli/entry_points.py)."""
from functools import partial

from qpicar_ros.cli.entry_points import run_node

NODE_MODULES = {"sim": "sim_bridge.sim_node"}

sim = partial(run_node, NODE_MODULES, "sim")
