"""`qpicar hardware-check` on fake devices."""
import pytest

from qpicar_ros.cli.main import main as qpicar
from qpicar_ros.hardware.check import check
from qpicar_ros.hardware.config import HardwareConfig, fake_devices

ADDR = 0x40


def _run(distances=None, **kwargs):
    config = HardwareConfig(use_fake_devices=True)
    devices = fake_devices(distances or [40, 50, 60, 70, 80, 90, 0, 0])
    lines = []
    ok = check(config, devices, out=lines.append, sleep=lambda _s: None, **kwargs)
    return ok, "\n".join(lines), devices.i2c_factory(1)


def test_table_sweep_and_no_motors_unless_asked():
    ok, text, bus = _run(samples=3)
    assert ok
    assert "front        1      50    50    50     0.50  ok" in text
    assert "left         5      90    90    90     0.90  ok" in text
    assert "steering left" in text and "steering right" in text
    assert "motors: not run" in text
    motor_writes = [w for w in bus.writes if w[1] in range(0x06 + 16, 0x06 + 24)]  # channels 4 and 5
    assert all(bus.counts(ADDR, ch)[2] for ch in (4, 5))
    assert {w[2] for w in motor_writes} <= {0x00, 0x10}  # only ever written "off"


def test_motors_pulse_only_with_the_flag_and_end_stopped():
    ok, text, bus = _run(motors=True, motor_duty=0.3)
    assert ok and "motors forward duty 30%" in text
    duty_off_l = round(0.3 * 4095) & 0xFF
    assert (ADDR, 0x06 + 16 + 2, duty_off_l) in bus.writes  # channel 4 OFF_L at 30 % duty once
    assert all(bus.counts(ADDR, ch)[2] for ch in (4, 5))  # stopped at the end


def test_unplugged_sensor_and_dead_bus_are_reported():
    ok, text, _ = _run(distances=[40, 0, 60, 70, 80, 90, 0, 0], samples=2)
    assert not ok and "always 0: sensor unplugged" in text
    config = HardwareConfig(use_fake_devices=True)
    devices = fake_devices()
    devices.spi_factory().errors.extend([OSError(5, "Input/output error")] * 1000)
    lines = []
    assert not check(config, devices, samples=2, sweep=False, out=lines.append, sleep=lambda _s: None)
    assert "NO READING" in "\n".join(lines)


def test_command_line_on_fake_devices(capsys, tmp_path):
    assert qpicar(["hardware-check", "--fake", "--no-sweep", "--samples", "1"]) == 0
    assert "result: OK" in capsys.readouterr().out
    params = tmp_path / "car.yaml"
    params.write_text("hardware:\n  ros__parameters:\n    channel_front: 0\n")  # clashes with left_diag
    assert qpicar(["hardware-check", "--fake", "--params-file", str(params)]) == 2
    assert "share an Octasonic channel" in capsys.readouterr().err


def test_params_file_as_launch_writes_it(tmp_path):
    from qpicar_ros.hardware.check import load_params

    params = tmp_path / "hardware.yaml"
    params.write_text("/hardware:\n  ros__parameters:\n    servo_straight_deg: 90.5\n")
    assert load_params(params) == {"servo_straight_deg": 90.5}
    params.write_text("- not a mapping\n")
    with pytest.raises(ValueError, match="no `hardware"):
        load_params(params)


def test_wheel_angle_from_the_full_lock_circle(capsys):
    import math

    from qpicar_ros.core.car_model import wheel_angle_from_circle

    # 30 deg wheels, 0.14 m wheelbase: the rear axle runs on R = 0.14 / tan 30 deg = 0.24249 m, D = 0.48497 m.
    assert math.degrees(wheel_angle_from_circle(0.48497, 0.14)) == pytest.approx(30.0, abs=0.001)
    assert math.degrees(wheel_angle_from_circle(0.28, 0.14)) == pytest.approx(45.0)  # R = L: tan = 1
    # The car's centre 0.07 m ahead of the rear axle runs on sqrt(R^2 + 0.07^2).
    centre = 2.0 * math.hypot(0.24249, 0.07)
    assert math.degrees(wheel_angle_from_circle(centre, 0.14, offset=0.07)) == pytest.approx(30.0, abs=0.001)
    with pytest.raises(ValueError):
        wheel_angle_from_circle(0.1, 0.14, offset=0.07)
    assert qpicar(["hardware-check", "--circle-diameter", "0.28", "--wheelbase", "0.14"]) == 0
    out = capsys.readouterr().out
    assert "atan(2 L / D)" in out and "45.0 deg" in out
    assert qpicar(["hardware-check", "--wheel-angle-recipe"]) == 0
    assert "D = (D_inner + D_outer) / 2" in capsys.readouterr().out
