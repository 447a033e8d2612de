"""The nodes' console scripts (setup.py): each imports its node module only once it runs.

The node modules import rclpy, numpy and (the agent) torch, which takes seconds; a Ctrl-C in that
time would otherwise print a KeyboardInterrupt traceback from deep inside an import. Here it ends
the process quietly with 0, as a Ctrl-C after start-up does (node_runner).
"""
import importlib
import os
import sys
from functools import partial

# Console script -> the module whose main() it runs.
NODE_MODULES = {
    "sim": "sim_bridge.sim_node",
    "discretiser": "qpicar_ros.discretiser_node",
    "recovery": "qpicar_ros.recovery_node",
    "agent": "qpicar_ros.agent_node",
    "hardware": "qpicar_ros.hardware_node",
    "recorder": "qpicar_ros.recorder_node",
}


def node_module(entry_point: str) -> str:
    """The node module behind a console script's 'module:function' (this module's functions map to NODE_MODULES)."""
    module, _, function = entry_point.partition(":")
    return NODE_MODULES[function] if module == __name__ else module


def _main(executable: str):
    try:
        module = importlib.import_module(NODE_MODULES[executable])
    except KeyboardInterrupt:
        sys.stderr.flush()
        os._exit(0)
    return module.main()


# One callable per console script of setup.py, named as the script.
sim = partial(_main, "sim")
discretiser = partial(_main, "discretiser")
recovery = partial(_main, "recovery")
agent = partial(_main, "agent")
hardware = partial(_main, "hardware")
recorder = partial(_main, "recorder")
