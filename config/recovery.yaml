# The crash-recovery node (msg_notes/recovery.md). Distances in metres, speeds m/s, angles rad, times s (ROS time).
# Every key repeats the default of its declaration (a params.field, qpicar_ros/core/params.py), which alone says
# its unit, range and meaning: `ros2 param describe recovery <name>`, and the table in msg_notes/recovery.md
# (test/test_params.py checks these values against it, test/test_param_docs.py the table). Change a default in the
# code, deviate per graph in qpicar_ros/core/graphs.py or on the command line (name:=value).
recovery:
  ros__parameters:
    use_stamped_cmd_vel: false
    executor: events
    crash_distance: 0.12
    corner_margin: 0.05
    near_distance: 0.20
    far_distance: 0.32
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14
    max_steering: 0.7853981633974483
    forward_speed: 0.25
    reverse_speed: 0.25
    reverse_steps: 3
    step_duration: 0.5
    pause_before: 1.0
    pause_after: 1.0
    rear_clearance: 0.20
    seed: 0
    stale_timeout: 0.5
    crash_log: ""
    diagnostics_period: 1.0
    stamp_tolerance: 5.0
    no_echo_timeout: 30.0
    readings_from_set: false
