"""The nodes' console scripts (setup.py): each imports its node module only once it runs.

The node modules import rclpy, numpy and (the agent) torch, which takes seconds; a Ctrl-C in that
time would otherwise print a KeyboardInterrupt traceback from deep inside an import. Here it ends
the process quietly with 0, as a Ctrl-C after start-up does (node_runner).
"""
import importlib
import os
import sys
from functools import partial

# Console script -> the module whose main() it runs (the simulator's: sim_bridge/node_scripts.py).
NODE_MODULES = {
    "discretiser": "qpicar_ros.nodes.discretiser_node",
    "recovery": "qpicar_ros.nodes.recovery_node",
    "agent": "qpicar_ros.nodes.agent_node",
    "hardware": "qpicar_ros.nodes.hardware_node",
    "recorder": "qpicar_ros.recording.recorder_node",
}


def node_module(entry_point: str) -> str:
    """The node module behind a console script's 'module:function' (a scripts module maps them in NODE_MODULES)."""
    module, _, function = entry_point.partition(":")
    return getattr(importlib.import_module(module), "NODE_MODULES", {}).get(function, module)


def run_node(node_modules: dict, executable: str):
    """Import node_modules[executable] and run its main(); a Ctrl-C during the import ends the process with 0."""
    try:
        module = importlib.import_module(node_modules[executable])
    except KeyboardInterrupt:
        sys.stderr.flush()
        os._exit(0)
    return module.main()


# One callable per console script of setup.py, named as the script.
discretiser = partial(run_node, NODE_MODULES, "discretiser")
recovery = partial(run_node, NODE_MODULES, "recovery")
agent = partial(run_node, NODE_MODULES, "agent")
hardware = partial(run_node, NODE_MODULES, "hardware")
recorder = partial(run_node, NODE_MODULES, "recorder")
