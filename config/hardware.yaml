# The hardware driver on the real car (msg_notes/hardware.md). Defaults; ros2 run qpicar_ros hardware
#   --ros-args --params-file config/hardware.yaml   (also read by `qpicar hardware-check --params-file`).
# Every key repeats the default of its dataclass field (qpicar_ros/core/params.py; test/test_params.py checks
# name, type, range and value): change a default in the code, deviate per graph in qpicar_ros/core/graphs.py or on
# the command line (name:=value).
hardware:
  ros__parameters:
    # Sonars: Octasonic breakout on SPI
    spi_bus: 0
    spi_device: 0
    spi_speed_hz: 50000
    board_sensor_count: 8
    board_interval: 0.05          # s after each sensor (the board's power-up value)
    board_max_distance_cm: 255    # raw 255 = no echo within range
    channel_left_diag: 0          # Octasonic channel map of the report's car (FACTS.md)
    channel_front: 1
    channel_right_diag: 2
    channel_rear: 3
    channel_right: 4
    channel_left: 5
    poll_rate: 10.0               # Hz
    zero_reading_means: invalid   # raw 0 -> NaN (sensor missing / not measured yet); too_close -> -inf
    max_reading_means: no_echo    # raw 255 -> +inf; max_range -> 2.55
    sonar_half_angle: 0.2617993877991494  # rad (15 deg, as the simulator): field_of_view 0.5236
    spi_retries: 2
    max_backoff: 2.0              # s
    # Steering and drive: PCA9685 on I2C bus 1, TB6612 direction pins on GPIO
    i2c_bus: 1
    pca9685_address: 64           # 0x40
    pwm_frequency: 50.0           # Hz
    servo_channel: 0
    servo_straight_deg: 86.86     # the report's calibration
    servo_min_pulse: 0.0006       # s at servo angle 0 deg (the kit's Servo.py)
    servo_max_pulse: 0.0024       # s at servo angle 180 deg
    servo_left_decreases_angle: true
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14             # m
    max_steering: 0.7853981633974483  # rad (45 deg) either side of straight
    forward_speed: 0.25         # m/s, every learning action
    reverse_speed: 0.25         # m/s (magnitude), the recovery reverse
    speed_scale: 0.65             # PWM duty at forward_speed (the report's speed 65)
    motor_pwm_channels: [4, 5]
    motor_direction_pins: [17, 27]
    motor_reversed: true          # the report's car: the kit's backward() drives forward
    cmd_vel_timeout: 0.5          # s without cmd_vel -> motors stop
    use_fake_devices: false
    fake_distances_cm: [100, 100, 100, 100, 100, 100, 100, 100]
