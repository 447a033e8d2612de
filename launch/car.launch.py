"""The real car: hardware driver, discretiser, recovery, agent (wall-clock time).

    ros2 launch qpicar_ros car.launch.py [namespace:=/car1] [node.param:=value ...] [param:=value ...]

The graph is defined once, in qpicar_ros/graphs.py ("car"), shared with `qpicar launch car`;
--show-args lists the arguments (qpicar_ros/launch_files.py), and an unknown one is refused.
"""
from qpicar_ros.launch_files import launch_description


def generate_launch_description():
    return launch_description("car")
