"""The car's ROS-free core: the logic the nodes, the headless runner and the Gymnasium env share.

layout.py          sonar names, actions, topic names: one place for the car and the graph
sonar_input.py     Range readings in (REP 117 checks), complete fresh sonar sets out; range_lineup.py, the agent's
discretise.py      ranges -> the report's five levels and its crash rule
recovery.py        the crash recovery's state machine; recovery_gate.py, which states the agent answers around it
tick.py            one control tick (StateSide, RecoverySide, AgentSide, ControlTick); rate_guard.py, outputs.py
message_records.py the records the nodes exchange, as dataclasses (ros/messages.py puts them in messages)
car_model.py       the bicycle model: a turn rate <-> a steering angle
params.py          node parameters as dataclass fields; node_params.py, the nodes' own; graphs.py, the three graphs
crashlog.py        the crash-log CSV; crash_stats.py, its metrics
atomic_io.py, file_lock.py, paths.py, unsaved.py: files written whole, one graph per file, where, and what failed

May import: the standard library, numpy, yaml and core. No rclpy, no message package, no other sub-package
(graphs.config_dir looks up an installed share/ with ament_index_python, imported inside the function).
"""
