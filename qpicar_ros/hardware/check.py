"""The bring-up check behind `qpicar hardware-check`: sonar table, steering sweep, motor pulse (no ROS)."""
import math
import time
from pathlib import Path

import yaml

from qpicar_ros.core.layout import SONAR_NAMES
from qpicar_ros.hardware.config import make_driver, make_poller


def load_params(path: Path) -> dict:
    """The `hardware: ros__parameters:` section of a ROS parameters file."""
    doc = yaml.safe_load(path.read_text())
    for key in ("hardware", "/hardware", "/**"):
        section = doc.get(key) if isinstance(doc, dict) else None
        if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
            return dict(section["ros__parameters"])
    raise ValueError(f"{path}: no `hardware: ros__parameters:` section")


def check(config, devices, samples=5, sweep=True, motors=False, motor_duty=0.3, motor_time=0.5,
          out=print, sleep=time.sleep) -> bool:
    if config.use_fake_devices:
        out("FAKE devices: nothing below comes from a car")
    sonars_ok = check_sonars(config, devices, samples, out, sleep)
    drive_ok = check_drive(config, devices, sweep, motors, motor_duty, motor_time, out, sleep)
    out("result: " + ("OK" if sonars_ok and drive_ok else "PROBLEMS (see above)"))
    return sonars_ok and drive_ok


def check_sonars(config, devices, samples, out, sleep) -> bool:
    poller = make_poller(config, devices)
    readings = {name: [] for name in SONAR_NAMES}
    try:
        for i in range(samples):
            poller.poll(math.inf)  # ignore the backoff: each sample is one deliberate attempt
            for name in SONAR_NAMES:
                readings[name].append(poller.last_raw.get(name))
            if i + 1 < samples:
                sleep(max(1.0 / config.poll_rate, config.board_interval * config.board_sensor_count))
    finally:
        poller.close()
    out(f"sonars: Octasonic on SPI {config.spi_bus}.{config.spi_device} at {config.spi_speed_hz} Hz, "
        f"{samples} samples (raw cm; '-' = read failed)")
    out(f"  {'sonar':<11}{'ch':>3}  {'raw cm':<{6 * samples}}{'range m':>9}  note")
    conversion = config.conversion()
    all_ok = True
    for name in SONAR_NAMES:
        raws = readings[name]
        good = [r for r in raws if r is not None]
        last = conversion.to_range(good[-1]) if good else math.nan
        ok, note = _note(raws, conversion.max_distance_cm)
        all_ok &= ok
        cells = "".join(f"{'-' if r is None else r:>6}" for r in raws)
        out(f"  {name:<11}{config.channels()[name]:>3}  {cells:<{6 * samples}}{last:>9.2f}  {note}")
    if poller.spi_errors or poller.impossible_readings:
        out(f"  SPI errors {poller.spi_errors}, impossible readings {poller.impossible_readings}: "
            f"{poller.last_error}")
    return all_ok


def _note(raws, max_cm) -> tuple[bool, str]:
    """(passed, note) for one sonar's samples; no echo at all is only a warning (nothing may be in range)."""
    if all(r is None for r in raws):
        return False, "NO READING (SPI wiring, board power, spi_device?)"
    if any(r is None for r in raws):
        return False, "some reads failed"
    if all(r == 0 for r in raws):
        return False, "always 0: sensor unplugged or broken"
    if all(r >= max_cm for r in raws):
        return True, "warning: never an echo (nothing within range?)"
    return True, "ok"


def check_drive(config, devices, sweep, motors, motor_duty, motor_time, out, sleep) -> bool:
    try:
        driver, resources = make_driver(config, devices)
    except Exception as exc:
        out(f"drive: PCA9685 at {config.pca9685_address:#04x} on i2c-{config.i2c_bus} or GPIO not available: {exc!r}")
        return False
    try:
        pwm = driver.steering.pwm
        out(f"drive: PCA9685 at {config.pca9685_address:#04x} on i2c-{config.i2c_bus}, prescale {pwm.prescale} "
            f"({pwm.actual_frequency:.2f} Hz)")
        steps = [("centre", 0.0)]
        if sweep:
            m = driver.car.max_steering
            steps += [("left", m), ("centre", 0.0), ("right", -m), ("centre", 0.0)]
        for label, steering in steps:
            counts = driver.steering.steer(steering)
            out(f"  steering {label:<6} {math.degrees(steering):+6.1f} deg -> servo {driver.steering.angle:6.2f} deg, "
                f"pulse {driver.steering.calibration.pulse(driver.steering.angle) * 1e6:6.0f} us, {counts} counts")
            sleep(0.6)
        if motors:
            for label, duty in (("forward", motor_duty), ("reverse", -motor_duty)):
                driver.motors.run(duty)
                pins = [int(pin.value) for pin in driver.motors.direction_pins]
                out(f"  motors {label:<7} duty {abs(duty):.0%} for {motor_time} s, direction pins {pins}")
                sleep(motor_time)
                driver.motors.stop()
                sleep(0.3)
            out("  did the wheels turn forward first? If not, flip motor_reversed.")
        else:
            out("  motors: not run (add --motors, with the wheels off the ground)")
        return True
    finally:
        driver.safe_stop()
        for resource in resources:
            resource.close()
