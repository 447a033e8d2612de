# The discretiser node (msg_notes/discretiser.md). Distances in metres, times in seconds of ROS time.
# Every key repeats the default of its declaration (a params.field, qpicar_ros/core/params.py), which alone says
# its unit, range and meaning: `ros2 param describe discretiser <name>`, and the table in msg_notes/discretiser.md
# (test/test_params.py checks these values against it, test/test_param_docs.py the table). Change a default in the
# code, deviate per graph in qpicar_ros/core/graphs.py or on the command line (name:=value).
discretiser:
  ros__parameters:
    use_stamped_cmd_vel: false
    executor: events
    crash_distance: 0.12
    near_distance: 0.20
    far_distance: 0.32
    corner_margin: 0.05
    stale_timeout: 0.5
    stale_check_period: 0.1
    diagnostics_period: 1.0
    clock_timeout: 2.0
    stamp_tolerance: 5.0
    no_echo_timeout: 30.0
    readings_from_set: false
    readings_in_state: false
