"""The nodes' console scripts (setup.py): each imports its node module only once it runs.

The node modules import rclpy, numpy and (the agent) torch, which takes seconds; a Ctrl-C in that
time would otherwise print a KeyboardInterrupt traceback from deep inside an import. Here it ends
the process quietly with 0, as a Ctrl-C after start-up does (node_runner).
"""
import importlib
import os
import signal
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
    """Import node_modules[executable] and run its main(); a Ctrl-C during the import ends the process with 0.

    By a SIGINT handler of its own while the module imports, not by catching KeyboardInterrupt alone: raised
    inside a library's import, the exception can meet a broad except there and be lost (an agent Ctrl-C'd 0.3 s
    into its start ran on; test_faults_process)."""
    previous = signal.signal(signal.SIGINT, _exit_quietly)
    try:
        module = importlib.import_module(node_modules[executable])
    except KeyboardInterrupt:  # a SIGINT before the handler above was set
        _exit_quietly()
    finally:
        signal.signal(signal.SIGINT, previous)
    return module.main()


def _exit_quietly(*_signal) -> None:
    sys.stderr.flush()
    os._exit(0)


# One callable per console script of setup.py, named as the script.
discretiser = partial(run_node, NODE_MODULES, "discretiser")
recovery = partial(run_node, NODE_MODULES, "recovery")
agent = partial(run_node, NODE_MODULES, "agent")
hardware = partial(run_node, NODE_MODULES, "hardware")
recorder = partial(run_node, NODE_MODULES, "recorder")
