"""The real car (wall-clock time): hardware driver, discretiser, recovery, agent.

    ros2 launch qpicar_ros car.launch.py [namespace:=/car1] [checkpoint:=FILE] [learn:=false] [node.param:=value ...]

Each node starts with its config/<node>.yaml, then what graph "car" of qpicar_ros/core/graphs.py gives it (the same
graph as `qpicar launch car`), then the command line's. Every parameter a node declares is an argument too
(--show-args lists them all), and an unknown one is refused (qpicar_ros/ros/launch_files.py).
"""
from functools import partial

from launch.actions import DeclareLaunchArgument
from launch_ros.actions import Node

from qpicar_ros.ros.launch_files import graph_launch_description, graph_parameters, if_recording

GRAPH = "car"
params = partial(graph_parameters, GRAPH)


def generate_launch_description():
    return graph_launch_description(GRAPH, arguments=[
        DeclareLaunchArgument("checkpoint", default_value="", description="the agent's policy file, loaded if present"),
        DeclareLaunchArgument("learn", default_value="", description="false: drive greedily, no updates, no saves"),
        DeclareLaunchArgument("use_fake_devices", default_value="", description="true: the driver on fake devices"),
    ], nodes=[
        Node(package="qpicar_ros", executable="hardware", name="hardware", parameters=[params("hardware")]),
        Node(package="qpicar_ros", executable="discretiser", name="discretiser", parameters=[params("discretiser")]),
        Node(package="qpicar_ros", executable="recovery", name="recovery", parameters=[params("recovery")]),
        Node(package="qpicar_ros", executable="agent", name="agent", parameters=[params("agent")]),
        Node(package="qpicar_ros", executable="recorder", name="recorder", parameters=[params("recorder")],
             condition=if_recording(GRAPH)),
    ])
