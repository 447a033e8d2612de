# The discretiser node (msg_notes/discretiser.md). Distances in metres, times in seconds of ROS time.
# Every key repeats the default of its dataclass field (qpicar_ros/core/params.py; test/test_params.py checks
# name, type, range and value): change a default in the code, deviate per graph in qpicar_ros/core/graphs.py or on
# the command line (name:=value).
discretiser:
  ros__parameters:
    use_stamped_cmd_vel: false  # true: cmd_vel is TwistStamped stamped with the tick it answers (the sim graph)
    executor: events            # events: rclpy's EventsExecutor (SingleThreaded where rclpy has none) | single
    crash_distance: 0.12      # level -1 at or below (the report's crash distance)
    near_distance: 0.20       # level 0 at or below
    far_distance: 0.32        # level 1 at or below, level 2 above
    corner_margin: 0.05       # a diagonal crashes at crash_distance - corner_margin (0.07)
    stale_timeout: 0.5        # a sonar without a valid reading for longer is stale: no state, zero Twist
    stale_check_period: 0.1   # how often staleness is checked (and the zero Twist sent while stale)
    diagnostics_period: 1.0   # /diagnostics period (wall s)
    clock_timeout: 2.0        # use_sim_time: /clock still for longer (wall s) is stopped: ERROR, car stopped
    stamp_tolerance: 5.0      # a Range stamped further than this from the clock is not used (msg_notes/faults.md)
    no_echo_timeout: 30.0     # a sonar reading only +inf for longer is flagged "stuck at no echo"
    readings_from_set: false  # true: the readings from sonar/set, not the Range topics (the sim graph)
