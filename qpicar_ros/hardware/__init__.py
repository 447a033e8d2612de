"""The real car's devices, without ROS: the Octasonic sonars over SPI, the PCA9685 over I2C, the drive rules.

config.py          every driver setting, and the devices built from it; drive.py, servo and motors from a Twist
octasonic.py       sonar readings as REP 117 ranges; pca9685.py, the PWM chip
check.py           `qpicar hardware-check`'s bring-up check; fakes.py, fake devices for tests and --fake

May import: the standard library, yaml, core and hardware; spidev, smbus2 and gpiozero only by name at run time
(config.py), so everything here imports on a machine without them.
"""
