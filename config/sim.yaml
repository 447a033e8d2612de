# The simulator node (msg_notes/sim.md). SI units: m, s, rad. The node is the clock source and never uses sim
# time itself. Every parameter is read-only after start-up.
# Every key repeats the default of its dataclass field (qpicar_ros/core/params.py; test/test_params.py checks
# name, type, range and value): change a default in the code, deviate per graph in qpicar_ros/core/graphs.py or on
# the command line (name:=value).
sim:
  ros__parameters:
    mode: realtime              # realtime (wall-clock timer) | lockstep (one control period per cmd_vel)
    real_time_factor: 1.0       # realtime: simulated s per wall s
    lockstep_timeout: 0.5       # lockstep: wall s without cmd_vel before advancing with a zero command (silent commander)
    cmd_timeout: 0.5            # realtime: sim s without cmd_vel before the car stops (0: hold forever)
    use_stamped_cmd_vel: false  # true: cmd_vel is geometry_msgs/TwistStamped
    executor: events            # events: rclpy's EventsExecutor (SingleThreaded where rclpy has none) | single
    seed: 0                     # start pose, sensor noise, resets
    markers_max_rate: 10.0      # sim/markers: most arrays per wall second (0: every tick)
    hold_for_recorder: false    # lockstep: tick 0 waits until the recorder subscribes (record:=true sets it)
    hold_timeout: 10.0          # hold_for_recorder: wall s to wait for the recorder
    # World
    arena_diameter: 1.45        # inner diameter of the circular wall
    wall_segments: 128          # the wall as a closed polygon (the sonars see the exact circle)
    car_length: 0.25
    car_width: 0.16
    rear_axle_x: -0.07          # rear axle position ahead of the car's centre (base_link)
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14             # m
    max_steering: 0.7853981633974483  # rad (45 deg) either side of straight
    forward_speed: 0.25         # m/s, every learning action
    reverse_speed: 0.25         # m/s (magnitude), the recovery reverse
    max_speed: 1.0              # |linear.x| clipped to this
    control_period: 0.25        # simulated s per step: one action of the real car
    substeps: 4                 # at least; more when a substep would move the car further than contact_skin
    contact_skin: 0.005         # the car touches a wall closer than this
    reset_clearance: 0.15       # least wall distance of the car's outline after a reset
    # Sonars
    sonar_half_angle: 0.2617993877991494  # 15 deg; Range.field_of_view is twice this
    sonar_rays: 5               # rays across each cone; the nearest echo wins
    sonar_noise_std: 0.005      # Gaussian noise before rounding to 1 cm
    sonar_dropout: 0.0          # probability of a NaN reading
    sonar_min_range: 0.02       # below: -inf (REP 117)
    sonar_max_range: 2.55       # beyond: +inf (REP 117)
    # Fidelity (sim_bridge/fidelity.py, msg_notes/sim.md "Fidelity profiles"): a named profile, then any of its
    # parameters changed: [] keeps the profile's value, a number sets it, [low, high] samples it once per episode.
    profile: car                # car (the real car's sensing and actuation) | ideal (exact, simultaneous, instant)
    sensing_ping_period: []     # s per board slot (car: [0.055, 0.065]); 0: all sonars at the step's instant
    sensing_board_channels: []  # slots per board cycle (car: 8)
    sensing_grazing_angle: []   # rad, no echo beyond this incidence (car: [0.611, 0.785], 35..45 deg)
    sensing_crosstalk_probability: []  # per ping (car: 0.0005)
    sensing_crosstalk_max_range: []    # m (car: 0.30)
    sensing_dropout: []         # per ping, NaN (car: 0.02)
    sensing_integer_cm: []      # truncate to whole cm (car: true)
    sensing_delay: []           # s a reading reaches the car later, capture times kept (car: 0; the stress set's sonar_delay)
    actuation_servo_slew_rate: []      # rad/s (car: 5.24, 60 deg per 0.2 s)
    actuation_max_wheel_angle: []      # rad at the servo's full lock (car: 0.384-0.489, 22-28 deg; ideal: max_steering)
    actuation_motor_time_constant: []  # s (car: 0.15)
    actuation_forward_duty: []  # PWM duty of forward_speed (0.65)
    actuation_deadband_duty: [] # (car: 0.2)
    actuation_battery: []       # speed factor (car: [0.85, 1.05])
    actuation_yaw_rate_scale: []       # slip (car: [0.85, 1.0])
    actuation_yaw_rate_noise_std: []   # rad/s (car: 0.15)
    actuation_substeps: []      # (1)
    # Extra obstacles (flat lists; leave out for the empty arena):
    # circle_obstacles: [0.3, 0.0, 0.05]           # x, y, radius, ...
    # segment_obstacles: [-0.2, 0.3, 0.2, 0.3]     # x1, y1, x2, y2, ...
