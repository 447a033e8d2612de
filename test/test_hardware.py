"""The hardware driver's core against fake devices at the library boundary (no ROS).

Fakes: an spidev.SpiDev answering like the Octasonic firmware, an smbus2.SMBus holding
PCA9685 registers, direction pins standing in for gpiozero's DigitalOutputDevice. Expected counts are computed here from
the datasheet formulas, not taken from the code under test.
"""
import math
from pathlib import Path

import pytest
import yaml

from qpicar_ros.core import params
from qpicar_ros.core.layout import SONAR_BY_NAME
from qpicar_ros.hardware.config import HardwareConfig, fake_devices, make_driver, make_poller
from qpicar_ros.hardware.fakes import FakeOctasonicSpi, FakeReadClock, FakeSMBus
from qpicar_ros.hardware.octasonic import OctasonicBoard, RangeConversion, open_board
from qpicar_ros.hardware.pca9685 import MODE1, PCA9685, PRE_SCALE, prescale_for

ADDR = 0x40
PERIOD_COUNTS_PER_SECOND = 25e6 / 122  # 4096 counts per period at 25 MHz / (4096 * (121 + 1))


def servo_counts(servo_deg):
    pulse = 600e-6 + servo_deg / 180.0 * 1800e-6
    return round(pulse * PERIOD_COUNTS_PER_SECOND)


def make(config=None, **overrides):
    config = config or HardwareConfig(use_fake_devices=True, **overrides)
    devices = fake_devices(config.fake_distances_cm)
    driver, resources = make_driver(config, devices)
    return driver, devices.i2c_factory(1), devices.output_pin


# --- PCA9685 ------------------------------------------------------------------------------------------------
def test_prescale_for_50_hz_is_121_and_limits_are_refused():
    assert prescale_for(50.0) == 121  # round(25e6 / (4096 * 50)) - 1 = round(122.07) - 1
    assert prescale_for(60.0) == 101
    with pytest.raises(ValueError):
        prescale_for(10.0)


def test_setup_writes_prescale_while_asleep_then_restarts():
    bus = FakeSMBus()
    pwm = PCA9685(bus, ADDR, 50.0)
    pwm.setup()
    writes = [(reg, val) for addr, reg, val in bus.writes if addr == ADDR]
    i = writes.index((PRE_SCALE, 121))
    mode1_before = [val for reg, val in writes[:i] if reg == MODE1]
    assert mode1_before[-1] & 0x10, "PRE_SCALE must be written while MODE1.SLEEP is set"
    final_mode1 = bus.registers[(ADDR, MODE1)]
    assert final_mode1 & 0x80 and not final_mode1 & 0x10  # restarted, awake
    assert pwm.actual_frequency == pytest.approx(50.03, abs=0.01)


# --- steering and motors ------------------------------------------------------------------------------------
@pytest.mark.parametrize(("steering_deg", "servo_deg"), [(0.0, 86.86), (45.0, 41.86), (-45.0, 131.86), (60.0, 41.86)])
def test_steering_angle_gives_the_kits_pulse(steering_deg, servo_deg):
    driver, bus, _ = make()
    driver.steering.steer(math.radians(steering_deg))
    assert bus.counts(ADDR, 0) == (0, servo_counts(servo_deg), False)


def test_twist_sets_steering_from_the_car_model_and_speed_scale():
    driver, bus, pins = make()
    car = driver.car
    v, w = car.action_twist(0)  # forward at full left
    driver.command(v, w, now=0.0)
    assert bus.counts(ADDR, 0)[1] == servo_counts(86.86 - 45.0)
    full_duty = round(0.65 * 4095)  # forward_speed runs at the report's 65 %
    assert bus.counts(ADDR, 4) == (0, full_duty, False)
    assert bus.counts(ADDR, 5) == (0, full_duty, False)
    driver.command(v / 2, 0.0, now=0.1)
    assert bus.counts(ADDR, 4)[1] == round(0.325 * 4095)
    assert bus.counts(ADDR, 0)[1] == servo_counts(86.86)


@pytest.mark.parametrize("reversed_polarity", [True, False])
def test_motor_polarity_flag_sets_direction_pins(reversed_polarity):
    driver, bus, pins = make(motor_reversed=reversed_polarity)
    driver.command(0.2, 0.0, now=0.0)
    forward_level = not reversed_polarity  # the report's car: direction pins low drive it forward
    assert [pins.pin(p).state for p in (17, 27)] == [forward_level, forward_level]
    driver.command(-0.2, 0.0, now=0.1)
    assert [pins.pin(p).state for p in (17, 27)] == [not forward_level, not forward_level]
    assert bus.counts(ADDR, 4)[1] == round(0.2 / driver.car.forward_speed * 0.65 * 4095)


def test_no_command_for_longer_than_timeout_stops_the_motors():
    driver, bus, _ = make(cmd_vel_timeout=0.5)
    driver.command(0.25, 0.0, now=10.0)
    assert not driver.check_timeout(10.4)
    assert not bus.counts(ADDR, 4)[2]
    assert driver.check_timeout(10.6)
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 5)[2]  # full-off bit set
    assert driver.timeouts == 1 and not driver.check_timeout(11.0)  # counted once


def test_emergency_stop_latches_until_released():
    driver, bus, _ = make()
    driver.command(0.25, 0.5, now=0.0)
    driver.emergency_stop(True)
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 0)[1] == servo_counts(86.86)
    assert driver.command(0.25, 0.0, now=0.1) is False
    assert bus.counts(ADDR, 4)[2]
    driver.emergency_stop(False)
    assert driver.command(0.25, 0.0, now=0.2) is True
    assert bus.counts(ADDR, 4) == (0, round(0.65 * 4095), False)


def test_start_stops_motors_and_centres_steering():
    _, bus, pins = make()
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 5)[2]
    assert bus.counts(ADDR, 0)[1] == servo_counts(86.86)
    assert pins.pin(17).state is False  # reversed kit: "forward" level, no backward twitch


# --- Octasonic ----------------------------------------------------------------------------------------------
def test_library_protocol_bytes_on_the_fake_board():
    spi = FakeOctasonicSpi([11, 22, 33, 44, 55, 66, 77, 88])
    spi.open(0, 0)
    board = OctasonicBoard(spi)
    assert board.get_sensor_reading(2) == 33
    assert board.get_sensor_reading(7) == 88
    # the library's handshake (no command, then 0x00); per request: command nibble | parameter, then 0x00
    # to clock the reply out
    assert spi.sent == [0x00, 0x00, 0x42, 0x00, 0x47, 0x00]


def test_open_board_configures_and_refuses_a_silent_bus():
    spi = FakeOctasonicSpi()
    board = open_board(lambda: spi, 0, 1, 50_000, 6, 0.02, 128)
    assert spi.opened == (0, 1) and spi.max_speed_hz == 50_000 and spi.mode == 0
    assert (spi.sensor_count, spi.interval, spi.max_distance) == (6, 2, 128)
    assert board.get_sensor_count() == 6
    silent = FakeOctasonicSpi()
    silent.PROTOCOL_VERSION = 0  # MISO not connected reads zeros
    with pytest.raises(OSError, match="no Octasonic board"):
        open_board(lambda: silent, 0, 0, 50_000, 8, 0.05, 255)
    assert silent.opened is None  # closed again


def test_raw_readings_become_rep117_ranges():
    conv = RangeConversion()
    assert conv.to_range(57) == pytest.approx(0.57)
    assert conv.to_range(255) == math.inf
    assert math.isnan(conv.to_range(0))
    assert conv.to_range(1) == -math.inf  # below min_range 2 cm
    assert RangeConversion(zero_means="too_close").to_range(0) == -math.inf
    assert RangeConversion(max_means="max_range").to_range(255) == pytest.approx(2.55)
    assert conv.possible(255) and not conv.possible(256) and not conv.possible(-1)
    assert not RangeConversion(max_distance_cm=128).possible(200)


def _poller(spi, retries=2):
    config = HardwareConfig(use_fake_devices=True, spi_retries=retries)
    devices = fake_devices()
    devices.spi_factory = lambda: spi
    return make_poller(config, devices)


def test_poller_maps_channels_to_sonars():
    poller = _poller(FakeOctasonicSpi([10, 20, 30, 40, 50, 60, 70, 80]))
    ranges = poller.poll(0.0)
    # msg_notes/facts.md: 0 left diag, 1 front, 2 right diag, 3 rear, 4 right, 5 left
    assert ranges == pytest.approx({"left_diag": 0.1, "front": 0.2, "right_diag": 0.3, "rear": 0.4,
                                    "right": 0.5, "left": 0.6})


def test_each_reading_is_stamped_with_the_time_its_channel_was_read():
    clock = FakeReadClock()
    poller = _poller(FakeOctasonicSpi([10, 20, 30, 40, 50, 60, 70, 80], clock=clock))
    ranges = poller.poll(1.0, clock)
    assert set(poller.read_stamps) == set(ranges) == set(SONAR_BY_NAME)
    for name, stamp in poller.read_stamps.items():  # the poll read each channel once
        assert [(SONAR_BY_NAME[name].channel, stamp)] == [r for r in clock.reads if r[0] == SONAR_BY_NAME[name].channel]
    assert len(set(poller.read_stamps.values())) == 6  # one after the other, 1 ms apart
    assert poller.poll(2.0) and poller.read_stamps == {}  # without a clock: no stamps


def test_spi_errors_are_retried_counted_and_survived():
    spi = FakeOctasonicSpi([50] * 8)
    poller = _poller(spi)
    assert len(poller.poll(0.0)) == 6
    spi.errors.extend([OSError(5, "Input/output error")] * 2)  # two failed attempts, third succeeds
    assert len(poller.poll(0.1)) == 6
    assert poller.spi_errors == 2 and poller.failed_reads == 0


def test_persistent_errors_silence_sensors_back_off_and_recover():
    spi = FakeOctasonicSpi([50] * 8)
    poller = _poller(spi, retries=1)
    assert len(poller.poll(0.0)) == 6
    spi.errors.extend([OSError(5, "Input/output error")] * 100)
    assert poller.poll(0.0) == {}  # nothing published: the sonars go stale
    assert poller.failed_reads == 6 and not poller.healthy
    errors_then = poller.spi_errors
    assert poller.poll(0.05) == {}  # backing off: not even tried
    assert poller.spi_errors == errors_then
    assert poller.poll(poller.next_attempt) == {}  # reopening fails too: waits twice as long
    assert poller.backoff == pytest.approx(0.2)
    spi.errors.clear()
    assert len(poller.poll(poller.next_attempt)) == 6  # reopened after the wait
    assert poller.healthy and poller.opens == 2


def test_impossible_values_are_retried_and_left_out():
    spi = FakeOctasonicSpi([50, 300, 50, 50, 50, 50, 50, 50])  # channel 1 (front) answers nonsense
    poller = _poller(spi)
    ranges = poller.poll(0.0)
    assert "front" not in ranges and len(ranges) == 5
    assert poller.impossible_readings == 3 and poller.failed_reads == 1


# --- configuration -----------------------------------------------------------------------------------------
def test_yaml_holds_the_defaults():
    yaml_path = Path(__file__).resolve().parents[1] / "config" / "hardware.yaml"
    values = yaml.safe_load(yaml_path.read_text())["hardware"]["ros__parameters"]
    defaults = HardwareConfig()
    default_values = params.values(defaults)  # the car model's keys live in its group
    for name, value in values.items():
        assert default_values[name] == pytest.approx(value), name
    assert HardwareConfig.from_mapping(values) == defaults


@pytest.mark.parametrize("bad", [{"channel_front": 0}, {"board_max_distance_cm": 100}, {"channel_left": 7,
                                 "board_sensor_count": 6}, {"motor_pwm_channels": [0, 5]}, {"pwm_frequency": 5.0}])
def test_bad_configuration_is_refused(bad):
    with pytest.raises(ValueError):
        HardwareConfig(**bad)


def test_make_driver_closes_what_it_opened_when_the_chip_is_missing():
    bus = FakeSMBus()
    bus.errors.append(OSError(121, "Remote I/O error"))
    devices = fake_devices()
    devices.i2c_factory = lambda _n: bus
    with pytest.raises(OSError):
        make_driver(HardwareConfig(use_fake_devices=True), devices)
    assert bus.closed
    assert all(pin.closed for pin in devices.output_pin.made.values())  # no GPIO left held


def test_fake_board_answers_the_library_like_the_firmware():
    spi = FakeOctasonicSpi()
    spi.open(0, 0)
    board = OctasonicBoard(spi)
    assert board.get_protocol_version() == 2
    assert board.get_firmware_version() == "1.1"
    board.set_sensor_count(6)
    assert board.get_sensor_count() == 6
    board.set_max_distance(7)  # 16 * (7 + 1) cm
    assert board.get_max_distance() == 7 and spi.max_distance == 128
    assert board.get_sensor_reading(9) == 0xFF  # no such sensor: the firmware's error code
