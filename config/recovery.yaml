# The crash-recovery node (msg_notes/recovery.md). Distances in metres, speeds m/s, angles rad, times s (ROS time).
# Every key repeats the default of its dataclass field (qpicar_ros/core/params.py; test/test_params.py checks
# name, type, range and value): change a default in the code, deviate per graph in qpicar_ros/core/graphs.py or on
# the command line (name:=value).
recovery:
  ros__parameters:
    use_stamped_cmd_vel: false  # true: cmd_vel is TwistStamped stamped with the tick it answers (the sim graph)
    executor: events            # events: rclpy's EventsExecutor (SingleThreaded where rclpy has none) | single
    crash_distance: 0.12      # crash: front at or below this ...
    corner_margin: 0.05       # ... or a diagonal at or below crash_distance - corner_margin
    near_distance: 0.20       # only validated here (ascending thresholds), used by the discretiser
    far_distance: 0.32
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14             # m
    max_steering: 0.7853981633974483  # rad (45 deg) either side of straight
    forward_speed: 0.25         # m/s, every learning action
    reverse_speed: 0.25         # m/s (magnitude), the recovery reverse
    reverse_steps: 3          # the report's three random backward steps
    step_duration: 0.5        # s per reverse step (0.10 m at 0.20 m/s)
    pause_before: 1.0         # stop after the crash (the original code's 1 s)
    pause_after: 1.0          # stop after the last step (the original code's 1 s)
    rear_clearance: 0.20      # reverse only while the rear sonar reads at least this
    seed: 0                   # random steerings are reproducible
    stale_timeout: 0.5        # no tick while a needed sonar has no valid reading for longer
    crash_log: ""             # empty: $QPICAR_DATA_DIR or ~/.local/share/qpicar_ros/crash_log.csv
    diagnostics_period: 1.0   # /diagnostics period (wall s): crash log, sonars, inputs
    stamp_tolerance: 5.0      # a Range stamped further than this from the clock is not used (msg_notes/faults.md)
    no_echo_timeout: 30.0     # a sonar reading only +inf for longer is flagged "stuck at no echo"
    readings_from_set: false  # true: the readings from sonar/set, not the Range topics (the sim graph)
