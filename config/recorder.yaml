# The recorder node (qpicar_ros/recording/recorder_node.py; `qpicar launch ... record:=true` adds it to a graph).
recorder:
  ros__parameters:
    output: ""          # MCAP file; empty: <data dir>/recordings/<date-time>.mcap (never overwritten)
    overwrite: false
    compression: zstd   # zstd | lz4 | none
    reliability: match  # match (the publishers', as ros2 bag record) | best_effort (volatile topics; a little cheaper)
    # topics: [sonar/front, sim/odom]   # leave out for every topic
