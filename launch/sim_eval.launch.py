"""Greedy evaluation of the agent's saved policy in the simulator: sim, discretiser, recovery, agent (learn false).

    ros2 launch qpicar_ros sim_eval.launch.py [checkpoint:=FILE] [namespace:=/car1] [seed:=1] [node.param:=value ...]

Each node starts with its config/<node>.yaml, then what graph "eval" of qpicar_ros/core/graphs.py gives it (the same
graph as `qpicar launch eval`: the agent's learn is false), then the command line's. Every parameter a node
declares is an argument too (--show-args lists them all), and an unknown one is refused
(qpicar_ros/ros/launch_files.py).
"""
from functools import partial

from launch.actions import DeclareLaunchArgument
from launch_ros.actions import Node

from qpicar_ros.ros.launch_files import graph_launch_description, graph_parameters, if_recording

GRAPH = "eval"
params = partial(graph_parameters, GRAPH)


def generate_launch_description():
    return graph_launch_description(GRAPH, arguments=[
        DeclareLaunchArgument("checkpoint", default_value="", description="the policy to evaluate (agent's file)"),
        DeclareLaunchArgument("algorithm", default_value="", description="the learner the checkpoint is of"),
        DeclareLaunchArgument("seed", default_value="", description="the sim's and the agent's seed"),
    ], nodes=[
        Node(package="qpicar_ros", executable="sim", name="sim", parameters=[params("sim")]),
        Node(package="qpicar_ros", executable="discretiser", name="discretiser", parameters=[params("discretiser")]),
        Node(package="qpicar_ros", executable="recovery", name="recovery", parameters=[params("recovery")]),
        Node(package="qpicar_ros", executable="agent", name="agent", parameters=[params("agent")]),
        Node(package="qpicar_ros", executable="recorder", name="recorder", parameters=[params("recorder")],
             condition=if_recording(GRAPH)),
    ])
