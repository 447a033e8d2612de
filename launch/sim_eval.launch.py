"""Greedy evaluation of the agent's saved policy in the simulator (agent.learn:=false).

    ros2 launch qpicar_ros sim_eval.launch.py [namespace:=/car1] [node.param:=value ...] [param:=value ...]

The graph is defined once, in qpicar_ros/graphs.py ("eval"), shared with `qpicar launch eval`;
--show-args lists the arguments (qpicar_ros/launch_files.py), and an unknown one is refused.
"""
from qpicar_ros.launch_files import launch_description


def generate_launch_description():
    return launch_description("eval")
