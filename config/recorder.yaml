# The recorder node (qpicar_ros/recorder_node.py; `qpicar launch ... record:=true` adds it to a graph).
recorder:
  ros__parameters:
    output: ""          # MCAP file; empty: <data dir>/recordings/<date-time>.mcap (never overwritten)
    overwrite: false
    compression: zstd   # zstd | lz4 | none
    reliability: best_effort   # best_effort | match (the publishers' own, as ros2 bag record: over a network)
    # topics: [sonar/front, sim/odom]   # leave out for every topic
