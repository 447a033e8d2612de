"""The rclpy glue every node shares, and the ROS around the nodes: launching, environment, probing topics.

ros_wiring.py      parameters declared from dataclasses, sonar subscriptions, latched QoS, /diagnostics
node_runner.py     every node's main(): init, spin (executors.py: which executor), quiet shutdown, exit codes
messages.py        core's records to and from std_msgs; cmd_vel.py, Twist or TwistStamped out
liveliness.py      a peer process or /clock that stopped
launcher.py        a graph (core/graphs.py) as one process per node, as `qpicar launch` runs it; launch_files.py,
                   what launch/*.launch.py share
ros_env.py         DDS on localhost, a ROS domain per run
topic_probe.py     a hidden node on the live graph: topic types, the QoS to subscribe with
msgdefs.py         the .msg definitions an MCAP recording carries

May import: the standard library, yaml, core and ros; rclpy, launch, launch_ros, ament_index_python and the
message packages.
"""
