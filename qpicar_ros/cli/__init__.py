"""How a user starts things: the `qpicar` command and the nodes' console scripts (setup.py).

main.py            `qpicar`: the car's verbs (commands/) and the lab's (entry-point group `qpicar.commands`)
commands/          one module per verb: run, launch, echo, topics, record, hardware-check
entry_points.py    `ros2 run qpicar_ros <node>`: each script imports its node module once it runs
__main__.py        `python -m qpicar_ros.cli`

May import: anything in qpicar_ros (core, learning, ros, hardware, recording, nodes). The lab's verbs come in by
entry point, never by import.
"""
