"""Every setting of the hardware driver in one dataclass, and the devices built from it (no ROS).

The node declares one parameter per field (qpicar_ros/core/params.py: description and range
from the field) and `qpicar hardware-check` reads the same fields from config/hardware.yaml,
so both drive the car with the same channel map and calibration. The car model
(wheelbase, max_steering, forward_speed, reverse_speed) is the group every node shares.
"""
import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass

from qpicar_ros.core import params
from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.layout import SONAR_BY_NAME, SONAR_MIN_RANGE, SONAR_NAMES
from qpicar_ros.hardware.drive import CarDriver, RearMotors, ServoCalibration, SpeedMapping, SteeringServo
from qpicar_ros.hardware.octasonic import (
    MAX_MEANS,
    ZERO_MEANS,
    RangeConversion,
    SonarPoller,
    open_board,
    valid_board_max_distance,
)
from qpicar_ros.hardware.pca9685 import PCA9685, prescale_for


def _param(default, description, low=None, high=None, choices=None):
    return params.field(default, description, low=low, high=high, choices=choices)


@dataclass
class HardwareConfig:
    # Sonars: Octasonic breakout on SPI.
    spi_bus: int = _param(0, "SPI bus of the Octasonic board", 0, 6)
    spi_device: int = _param(0, "SPI chip select of the Octasonic board (the library's 'channel')", 0, 3)
    spi_speed_hz: int = _param(50_000, "SPI clock (Hz); the octasonic library uses 600", 600, 4_000_000)
    board_sensor_count: int = _param(8, "sensors the board polls in turn (channels 0..count-1)", 1, 8)
    board_interval: float = _param(0.05, "board's pause after each sensor, s (10 ms steps; power-up 50 ms)", 0.0, 0.15)
    board_max_distance_cm: int = _param(255, "board's max distance, cm: 255 (power-up) or a multiple of 16 up to 240",
                                        16, 255)
    channel_left_diag: int = _param(SONAR_BY_NAME["left_diag"].channel, "Octasonic channel of the left diagonal sonar",
                                    0, 7)
    channel_front: int = _param(SONAR_BY_NAME["front"].channel, "Octasonic channel of the front sonar", 0, 7)
    channel_right_diag: int = _param(SONAR_BY_NAME["right_diag"].channel,
                                     "Octasonic channel of the right diagonal sonar", 0, 7)
    channel_left: int = _param(SONAR_BY_NAME["left"].channel, "Octasonic channel of the left side sonar", 0, 7)
    channel_right: int = _param(SONAR_BY_NAME["right"].channel, "Octasonic channel of the right side sonar", 0, 7)
    channel_rear: int = _param(SONAR_BY_NAME["rear"].channel, "Octasonic channel of the rear sonar", 0, 7)
    poll_rate: float = _param(10.0, "sonar reads and Range publications per second", 0.5, 50.0)
    zero_reading_means: str = _param("invalid", "raw 0 (echo never rose: sensor missing, or not measured yet): "
                                     "invalid -> NaN, too_close -> -inf", choices=ZERO_MEANS)
    max_reading_means: str = _param("no_echo", "raw board max (no echo in time): no_echo -> +inf, "
                                    "max_range -> max_range", choices=MAX_MEANS)
    sonar_half_angle: float = _param(math.radians(15.0), "half the sonar cone, rad (as the sim's); Range.field_of_view "
                                     "is twice this", 0.0, 1.5)
    spi_retries: int = _param(2, "extra attempts at a failed or impossible reading", 0, 10)
    max_backoff: float = _param(2.0, "longest wait between attempts while the board fails, s", 0.1, 60.0)
    # Steering and drive: PCA9685 on I2C, TB6612 direction pins on GPIO.
    i2c_bus: int = _param(1, "I2C bus of the PCA9685", 0, 20)
    pca9685_address: int = _param(0x40, "I2C address of the PCA9685", 0x03, 0x77)
    pwm_frequency: float = _param(50.0, "PCA9685 PWM frequency, Hz (servo frame 20 ms)", 24.0, 1526.0)
    servo_channel: int = _param(0, "PCA9685 channel of the steering servo", 0, 15)
    servo_straight_deg: float = _param(86.86, "servo angle for straight ahead, deg (the report's car)", 0.0, 180.0)
    servo_min_pulse: float = _param(600e-6, "servo pulse at servo angle 0 deg, s (kit: 600 us)", 100e-6, 3000e-6)
    servo_max_pulse: float = _param(2400e-6, "servo pulse at servo angle 180 deg, s (kit: 2400 us)", 100e-6, 3000e-6)
    servo_left_decreases_angle: bool = _param(True, "turning left lowers the servo angle (the kit's convention)")
    car_model: CarModel = params.group(CarModel)  # Twist -> steering; forward_speed runs at speed_scale duty
    speed_scale: float = _param(0.65, "PWM duty at forward_speed (the report's speed 65 %)", 0.0, 1.0)
    motor_pwm_channels: list = _param([4, 5], "PCA9685 channels of the rear motors' PWM inputs (kit: 4, 5)")
    motor_direction_pins: list = _param([17, 27], "BCM GPIOs of the rear motors' direction inputs (kit: 17, 27)")
    motor_reversed: bool = _param(True, "motors wired reversed (the report's car: the kit's backward() drives forward)")
    cmd_vel_timeout: float = _param(0.5, "no cmd_vel for this long (steady clock, s) -> motors stop", 0.05, 10.0)
    use_fake_devices: bool = _param(False, "drive fake SPI/I2C/GPIO devices instead of the car (no hardware needed)")
    fake_distances_cm: list = _param([100] * 8, "readings of the fake board's 8 channels, cm")

    def __post_init__(self):
        channels = list(self.channels().values())
        if len(set(channels)) != len(channels):
            raise ValueError(f"two sonars share an Octasonic channel: {self.channels()}")
        if max(channels) >= self.board_sensor_count:
            raise ValueError(f"channel {max(channels)} is not polled with board_sensor_count={self.board_sensor_count}")
        if not valid_board_max_distance(self.board_max_distance_cm):
            raise ValueError(f"board_max_distance_cm={self.board_max_distance_cm}: 255 or a multiple of 16 <= 240")
        if len(self.motor_pwm_channels) != len(self.motor_direction_pins) or not self.motor_pwm_channels:
            raise ValueError("motor_pwm_channels and motor_direction_pins need one entry per motor")
        if self.servo_channel in self.motor_pwm_channels:
            raise ValueError("the servo and a motor share a PCA9685 channel")
        if self.servo_min_pulse >= self.servo_max_pulse:
            raise ValueError("servo_min_pulse must be below servo_max_pulse")
        prescale_for(self.pwm_frequency)

    @classmethod
    def from_mapping(cls, values: dict) -> "HardwareConfig":
        known = {spec.name for spec in params.specs(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown hardware parameters: {', '.join(unknown)}")
        return params.build(cls, values)

    def channels(self) -> dict[str, int]:
        return {name: getattr(self, f"channel_{name}") for name in SONAR_NAMES}

    def conversion(self) -> RangeConversion:
        return RangeConversion(SONAR_MIN_RANGE, self.board_max_distance_cm, self.zero_reading_means,
                               self.max_reading_means)

    def car(self) -> CarModel:
        return self.car_model


@dataclass
class Devices:
    """How to reach the hardware: factories of an spidev.SpiDev, an smbus2.SMBus and a direction pin (a
    gpiozero.DigitalOutputDevice: `output_pin(gpio number, initial_value)`)."""

    spi_factory: Callable[[], object]
    i2c_factory: Callable[[int], object]
    output_pin: Callable[[int, bool], object]


class LibraryMissing(ValueError):
    """A hardware library the real devices need is not installed: the node refuses in one line (issue 22: a
    traceback ending in ModuleNotFoundError, whatever parameter was wrong as well)."""


def _hardware_library(name: str):
    try:
        return importlib.import_module(name)
    except ImportError as err:
        raise LibraryMissing(f"use_fake_devices:=false needs the {name} library, which cannot be imported ({err}): "
                             "install the hardware extra on the car (pip install '.[hardware]'), or set "
                             "use_fake_devices:=true") from None


def real_devices() -> Devices:
    smbus2, spidev = _hardware_library("smbus2"), _hardware_library("spidev")
    return Devices(spidev.SpiDev, smbus2.SMBus, _gpiozero_output_pin)


def _gpiozero_output_pin(number: int, initial_value: bool):
    gpiozero = _hardware_library("gpiozero")  # its default pin library: lgpio / RPi.GPIO on the Pi
    return gpiozero.DigitalOutputDevice(number, initial_value=initial_value)


def fake_devices(distances_cm=None, clock=None) -> Devices:
    """Fake SPI board (its readings advancing `clock`, a FakeReadClock, when given), I2C bus and pins."""
    from qpicar_ros.hardware.fakes import FakeOctasonicSpi, FakePins, FakeSMBus

    spi = FakeOctasonicSpi(distances_cm, clock)
    bus = FakeSMBus()
    return Devices(lambda: spi, lambda _bus: bus, FakePins())


def devices_for(config: HardwareConfig) -> Devices:
    return fake_devices(config.fake_distances_cm) if config.use_fake_devices else real_devices()


def make_poller(config: HardwareConfig, devices: Devices) -> SonarPoller:
    def _open():
        return open_board(devices.spi_factory, config.spi_bus, config.spi_device, config.spi_speed_hz,
                          config.board_sensor_count, config.board_interval, config.board_max_distance_cm)

    return SonarPoller(_open, config.channels(), config.conversion(), retries=config.spi_retries,
                       min_backoff=1.0 / config.poll_rate, max_backoff=config.max_backoff)


def make_driver(config: HardwareConfig, devices: Devices) -> tuple[CarDriver, list]:
    """A started CarDriver (motors off, wheels straight) and the resources to close afterwards."""
    bus = devices.i2c_factory(config.i2c_bus)
    pins = []
    try:
        pwm = PCA9685(bus, config.pca9685_address, config.pwm_frequency)
        pwm.setup()
        calibration = ServoCalibration(config.servo_channel, config.servo_straight_deg, config.servo_min_pulse,
                                       config.servo_max_pulse, config.servo_left_decreases_angle)
        car = config.car()
        steering = SteeringServo(pwm, calibration, car.max_steering)
        # Pins start at the level that means "forward", so nothing twitches backward at start-up.
        pins = [devices.output_pin(pin, not config.motor_reversed) for pin in config.motor_direction_pins]
        motors = RearMotors(pwm, config.motor_pwm_channels, pins, config.motor_reversed)
        driver = CarDriver(steering, motors, car, SpeedMapping(car.forward_speed, config.speed_scale),
                           config.cmd_vel_timeout)
        driver.start()
    except BaseException:
        for pin in pins:
            pin.close()
        bus.close()
        raise
    return driver, [*pins, bus]
