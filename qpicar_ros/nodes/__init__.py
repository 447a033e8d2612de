"""The car's nodes, one per module: each wires a part of core/tick.py to its topics (`ros2 run qpicar_ros <node>`).

discretiser_node.py  six sonars in, `state` out (the tick's StateSide)
recovery_node.py     the crash rule and the reverse steps; `crash`, `recovery/*`, cmd_vel (RecoverySide)
agent_node.py        `state` in, the learner's action out on cmd_vel (AgentSide, learning/)
hardware_node.py     the real car: Octasonic sonars out, cmd_vel to servo and motors (hardware/)
The recorder node is recording/recorder_node.py; the simulator's is the lab's, sim_bridge/sim_node.py.

May import: anything in qpicar_ros (core, learning, ros, hardware, recording) but cli, and never another node:
what two nodes share belongs in ros/ros_wiring.py.
"""
