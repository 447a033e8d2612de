# The simulator node (msg_notes/sim.md). SI units: m, s, rad. The node is the clock source and never uses sim
# time itself. Every parameter is read-only after start-up.
# Every key repeats the default of its declaration (a params.field, qpicar_ros/core/params.py), which alone says
# its unit, range and meaning: `ros2 param describe sim <name>`, and the table in msg_notes/sim.md
# (test/test_params.py checks these values against it, test/test_param_docs.py the table). Change a default in the
# code, deviate per graph in qpicar_ros/core/graphs.py or on the command line (name:=value).
sim:
  ros__parameters:
    mode: realtime
    real_time_factor: 1.0
    lockstep_timeout: 0.5
    cmd_timeout: 0.5
    use_stamped_cmd_vel: false
    executor: events
    seed: 0
    markers_max_rate: 10.0
    hold_for_recorder: false
    hold_for_commander: ""
    # hold_for_readers: [discretiser, recovery]   # leave out for any one subscriber of sonar/set
    hold_timeout: 10.0
    # World
    arena_diameter: 1.45
    wall_segments: 128
    car_length: 0.25
    car_width: 0.16
    rear_axle_x: -0.07
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14
    max_steering: 0.7853981633974483
    forward_speed: 0.25
    reverse_speed: 0.25
    max_speed: 1.0
    control_period: 0.25
    substeps: 4
    contact_skin: 0.005
    reset_clearance: 0.15
    # Sonars
    sonar_half_angle: 0.2617993877991494
    sonar_rays: 5
    sonar_noise_std: 0.005
    sonar_dropout: 0.0
    sonar_min_range: 0.02
    sonar_max_range: 2.55
    # Fidelity (sim_bridge/fidelity.py, msg_notes/sim.md "Fidelity profiles"): a named profile, then any of its
    # parameters changed: [] keeps the profile's value, a number sets it, [low, high] samples it once per episode.
    # The profiles' values: sim_bridge/fidelity.py (PROFILES) and msg_notes/sim.md's table of the fields.
    profile: car
    sensing_ping_period: []
    sensing_board_channels: []
    sensing_grazing_angle: []
    sensing_crosstalk_probability: []
    sensing_crosstalk_max_range: []
    sensing_dropout: []
    sensing_integer_cm: []
    sensing_delay: []
    actuation_servo_slew_rate: []
    actuation_max_wheel_angle: []
    actuation_motor_time_constant: []
    actuation_forward_duty: []
    actuation_deadband_duty: []
    actuation_battery: []
    actuation_yaw_rate_scale: []
    actuation_yaw_rate_noise_std: []
    actuation_substeps: []
    # Extra obstacles (flat lists; leave out for the empty arena):
    # circle_obstacles: [0.3, 0.0, 0.05]           # x, y, radius, ...
    # segment_obstacles: [-0.2, 0.3, 0.2, 0.3]     # x1, y1, x2, y2, ...
