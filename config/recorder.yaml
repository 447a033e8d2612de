# The recorder node (qpicar_ros/recording/recorder_node.py; `qpicar launch ... record:=true` adds it to a graph).
# Every key repeats the default of its declaration (a params.field, qpicar_ros/core/params.py), which alone says
# its unit, range and meaning: `ros2 param describe recorder <name>`, and the table in msg_notes/cli.md
# (test/test_params.py checks these values against it, test/test_param_docs.py the table). Change a default in the
# code, deviate per graph in qpicar_ros/core/graphs.py or on the command line (name:=value).
recorder:
  ros__parameters:
    output: ""
    overwrite: false
    compression: zstd
    reliability: match
    # topics: [sonar/front, sim/odom]   # leave out for every topic
