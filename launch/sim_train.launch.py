"""Train in the simulator (lockstep, faster than real time): sim, discretiser, recovery, agent.

    ros2 launch qpicar_ros sim_train.launch.py [namespace:=/car1] [node.param:=value ...] [param:=value ...]

The graph is defined once, in qpicar_ros/graphs.py ("sim"), shared with `qpicar launch sim`;
--show-args lists the arguments (qpicar_ros/launch_files.py), and an unknown one is refused.
"""
from qpicar_ros.launch_files import launch_description


def generate_launch_description():
    return launch_description("sim")
