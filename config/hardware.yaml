# The hardware driver on the real car (msg_notes/hardware.md). Defaults; ros2 run qpicar_ros hardware
#   --ros-args --params-file config/hardware.yaml   (also read by `qpicar hardware-check --params-file`).
# Every key repeats the default of its declaration (a params.field, qpicar_ros/core/params.py), which alone says
# its unit, range and meaning: `ros2 param describe hardware <name>`, and the table in msg_notes/hardware.md
# (test/test_params.py checks these values against it, test/test_param_docs.py the table). Change a default in the
# code, deviate per graph in qpicar_ros/core/graphs.py or on the command line (name:=value).
hardware:
  ros__parameters:
    # Sonars: Octasonic breakout on SPI
    spi_bus: 0
    spi_device: 0
    spi_speed_hz: 50000
    board_sensor_count: 8
    board_interval: 0.05
    board_max_distance_cm: 255
    channel_left_diag: 0
    channel_front: 1
    channel_right_diag: 2
    channel_rear: 3
    channel_right: 4
    channel_left: 5
    poll_rate: 10.0
    zero_reading_means: invalid
    max_reading_means: no_echo
    sonar_half_angle: 0.2617993877991494
    spi_retries: 2
    max_backoff: 2.0
    # Steering and drive: PCA9685 on I2C bus 1, TB6612 direction pins on GPIO
    i2c_bus: 1
    pca9685_address: 64
    pwm_frequency: 50.0
    servo_channel: 0
    servo_straight_deg: 86.86
    servo_min_pulse: 0.0006
    servo_max_pulse: 0.0024
    servo_left_decreases_angle: true
    # The car model (qpicar_ros/core/car_model.py): the same four keys in sim, agent, recovery and hardware, so a
    # graph-wide wheelbase:= or max_steering:= reaches every node that turns steering into a turn rate or back.
    wheelbase: 0.14
    max_steering: 0.7853981633974483
    forward_speed: 0.25
    reverse_speed: 0.25
    speed_scale: 0.65
    motor_pwm_channels: [4, 5]
    motor_direction_pins: [17, 27]
    motor_reversed: true
    cmd_vel_timeout: 0.5
    use_fake_devices: false
    fake_distances_cm: [100, 100, 100, 100, 100, 100, 100, 100]
