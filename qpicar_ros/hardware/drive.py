"""Steering servo, rear motors and the safety rules that drive them from a Twist (no ROS).

Calibration follows the SunFounder PiCar-S kit (its published picar/front_wheels.py,
Servo.py, back_wheels.py, TB6612.py):
- the steering servo maps 0..180 deg to a pulse of 600..2400 us (Servo.py); straight
  ahead is 86.86 deg on the report's car and the car turns left at straight - 45 deg,
  right at straight + 45 deg, so the servo angle falls as the car turns left;
- each rear motor has a PWM input on the PCA9685 (channels 4 and 5; 0..100 % -> 0..4095
  counts) and a direction input on a GPIO (BCM 17 and 27) of the TB6612 driver;
- the report's car has its motors wired reversed: the kit's `backward()` drives it forward.
"""
import math
from dataclasses import dataclass

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.hardware.pca9685 import check_channel


@dataclass(frozen=True)
class ServoCalibration:
    channel: int = 0
    straight_deg: float = 86.86  # servo angle at which the car drives straight (report)
    min_pulse: float = 600e-6  # s, at servo angle 0 deg (kit's Servo.py)
    max_pulse: float = 2400e-6  # s, at servo angle 180 deg
    left_decreases_angle: bool = True  # the kit turns left toward smaller servo angles

    def servo_angle(self, steering: float) -> float:
        """Servo angle (deg, 0..180) for a steering angle (rad, REP 103: positive = left)."""
        sign = -1.0 if self.left_decreases_angle else 1.0
        return min(180.0, max(0.0, self.straight_deg + sign * math.degrees(steering)))

    def pulse(self, servo_angle_deg: float) -> float:
        """Pulse width (s) for a servo angle (deg): linear from min_pulse at 0 to max_pulse at 180."""
        return self.min_pulse + servo_angle_deg / 180.0 * (self.max_pulse - self.min_pulse)


class SteeringServo:
    def __init__(self, pwm, calibration: ServoCalibration, max_steering: float):
        check_channel(calibration.channel, "servo_channel")
        self.pwm = pwm
        self.calibration = calibration
        self.max_steering = max_steering
        self.angle = None  # last servo angle written (deg)

    def steer(self, steering: float) -> int:
        """Set the front wheels to `steering` rad (clipped to +-max_steering); returns the OFF count."""
        steering = max(-self.max_steering, min(self.max_steering, steering))
        self.angle = self.calibration.servo_angle(steering)
        return self.pwm.set_pulse(self.calibration.channel, self.calibration.pulse(self.angle))

    def centre(self) -> int:
        return self.steer(0.0)


class RearMotors:
    """Both rear motors together: one PWM channel and one direction pin each (TB6612)."""

    def __init__(self, pwm, pwm_channels, direction_pins, reversed_polarity: bool = True):
        if len(pwm_channels) != len(direction_pins):
            raise ValueError("one direction pin per motor PWM channel")
        self.pwm = pwm
        # Checked here, before any command: a channel the chip does not have would fail every command later.
        self.pwm_channels = tuple(check_channel(c, "motor_pwm_channels") for c in pwm_channels)
        self.direction_pins = tuple(direction_pins)  # gpiozero DigitalOutputDevice (or a fake: .value)
        self.reversed_polarity = reversed_polarity
        self.duty = 0.0  # signed, + = forward

    def run(self, duty: float) -> None:
        """Signed duty cycle -1..1 (+ forward); 0 stops both motors."""
        duty = max(-1.0, min(1.0, duty))
        if duty == 0.0:
            self.stop()
            return
        # The TB6612 direction input: high = the kit's "forward" unless the motors are wired reversed.
        level = (duty > 0.0) != self.reversed_polarity
        for pin in self.direction_pins:
            pin.value = level
        for channel in self.pwm_channels:
            self.pwm.set_duty(channel, abs(duty))
        self.duty = duty

    def stop(self) -> None:
        self.duty = 0.0
        for channel in self.pwm_channels:
            self.pwm.set_off(channel)


@dataclass(frozen=True)
class SpeedMapping:
    """Speed (m/s) -> PWM duty: the car model's forward speed runs at `speed_scale` (the report's 65 %).

    The duty is clamped to +-speed_scale, not +-1: the car was calibrated, and learned, at that speed
    (forward and the recovery reverse alike), so a faster command (a teleop tool, a bad message) runs
    it at the configured maximum, never at 100 % PWM.
    """

    forward_speed: float = CarModel().forward_speed
    speed_scale: float = 0.65
    min_speed: float = 0.01  # m/s; slower commands stop the motors (they would only hum)

    def duty(self, linear_x: float) -> float:
        if abs(linear_x) < self.min_speed:
            return 0.0
        return max(-self.speed_scale, min(self.speed_scale, linear_x / self.forward_speed * self.speed_scale))


class CarDriver:
    """Twist in, servo and motors out, with the safety rules: command timeout and a latched emergency stop.

    `now` is a steady clock (s): the timeout must fire even when ROS time stands still.
    """

    def __init__(self, steering: SteeringServo, motors: RearMotors, car: CarModel, speed: SpeedMapping,
                 timeout: float = 0.5):
        self.steering = steering
        self.motors = motors
        self.car = car
        self.speed = speed
        self.timeout = timeout
        self.estopped = False
        self.last_command_time = None  # None: stopped, no live command
        self.timeouts = 0  # times the watchdog stopped the car
        self.non_finite_commands = 0  # NaN/inf Twists refused (the car stopped instead); diagnostics WARN on them

    def start(self) -> None:
        self.motors.stop()
        self.steering.centre()

    def command(self, linear_x: float, angular_z: float, now: float) -> bool:
        """Apply a Twist; returns False (and keeps the car stopped) while the emergency stop is latched
        or when the Twist is not finite (counted in `non_finite_commands`)."""
        if self.estopped:
            self.motors.stop()
            return False
        if not (math.isfinite(linear_x) and math.isfinite(angular_z)):
            self.non_finite_commands += 1
            self.safe_stop()
            return False
        self.steering.steer(self.car.steering_from_twist(linear_x, angular_z))
        self.motors.run(self.speed.duty(linear_x))
        self.last_command_time = now if self.motors.duty else None
        return True

    def check_timeout(self, now: float) -> bool:
        """Stop the motors when the last moving command is older than `timeout`; True when it stopped them."""
        if self.last_command_time is None or now - self.last_command_time <= self.timeout:
            return False
        self.motors.stop()
        self.last_command_time = None
        self.timeouts += 1
        return True

    def emergency_stop(self, engage: bool) -> None:
        """Engage (latch) or release the emergency stop; engaging stops the motors at once."""
        self.estopped = engage
        if engage:
            self.safe_stop()

    def safe_stop(self) -> None:
        """Motors off first (that matters most), then wheels straight."""
        self.last_command_time = None
        try:
            self.motors.stop()
        finally:
            self.steering.centre()
