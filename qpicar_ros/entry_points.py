"""The nodes' console scripts (setup.py): each imports its node module only once it runs.

The node modules import rclpy, numpy and (the agent) torch, which takes seconds; a Ctrl-C in that
time would otherwise print a KeyboardInterrupt traceback from deep inside an import. Here it ends
the process quietly with 0, as a Ctrl-C after start-up does (node_runner).
"""
import importlib
import os
import sys


def _main(module_name: str):
    try:
        module = importlib.import_module(module_name)
    except KeyboardInterrupt:
        sys.stderr.flush()
        os._exit(0)
    return module.main()


def sim():
    return _main("sim_bridge.sim_node")


def discretiser():
    return _main("qpicar_ros.discretiser_node")


def recovery():
    return _main("qpicar_ros.recovery_node")


def agent():
    return _main("qpicar_ros.agent_node")


def hardware():
    return _main("qpicar_ros.hardware_node")
