"""The per-step models that apply a sampled FidelityProfile (no ROS): the drivetrain, the pose history the
sonars are read from, the Octasonic board's ping slots, and one ping's reading. The profiles themselves and
why each effect exists: sim_bridge/fidelity.py.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # only annotations: fidelity.py re-exports this module, so no runtime import back
    from sim_bridge.fidelity import ActuationFidelity, SensingFidelity


# -- actuation -------------------------------------------------------------------------------------------------
class Drivetrain:
    """Servo, linkage and motor state of one car, advanced substep by substep (the World moves the body)."""

    def __init__(self, actuation: ActuationFidelity, max_steering: float, forward_speed: float, wheelbase: float):
        self.max_steering = max_steering
        self.forward_speed = forward_speed
        self.wheelbase = wheelbase
        self.retune(actuation)
        self.servo = 0.0  # rad, servo angle from straight (positive = left)
        self.speed = 0.0  # m/s, the car's speed now

    def retune(self, actuation: ActuationFidelity) -> None:
        """Take a new episode's sampled values; the servo angle and the speed carry on."""
        self.a = actuation  # sampled: plain numbers
        wheel = actuation.max_wheel_angle
        self.linkage = 1.0 if wheel is None else wheel / self.max_steering  # wheel angle per servo angle

    def stop(self) -> None:
        """Blocked by a wall or put somewhere by a reset: the wheels stand still."""
        self.speed = 0.0

    def steady_speed(self, linear_x: float) -> float:
        """The speed the motor settles at for a commanded linear.x (m/s), through the driver's PWM duty."""
        a = self.a
        duty = min(1.0, abs(linear_x) / self.forward_speed * a.forward_duty)
        if duty <= a.deadband_duty:
            return 0.0
        magnitude = self.forward_speed * a.battery * (duty - a.deadband_duty) / (a.forward_duty - a.deadband_duty)
        return math.copysign(magnitude, linear_x)

    def substep(self, servo_target: float, speed_target: float, dt: float, yaw_noise: float) -> tuple[float, float]:
        """Advance the servo and the motor by dt; return the (speed, yaw rate) to move the car with over dt."""
        a = self.a
        s0, gap = self.servo, servo_target - self.servo
        ramp = abs(gap) / a.servo_slew_rate  # s the servo needs to get there
        if ramp >= dt:
            self.servo = s0 + math.copysign(a.servo_slew_rate * dt, gap)
            servo_mean = 0.5 * (s0 + self.servo)
        else:  # the ramp, then holding the target: the servo angle's mean over dt
            self.servo = servo_target
            servo_mean = (0.5 * (s0 + servo_target) * ramp + servo_target * (dt - ramp)) / dt
        v0 = self.speed
        if a.motor_time_constant > 0.0:
            decay = math.exp(-dt / a.motor_time_constant)
            self.speed = speed_target + (v0 - speed_target) * decay
            # The mean speed over dt of the exponential approach: the exact distance travelled.
            mean = speed_target + (v0 - speed_target) * a.motor_time_constant / dt * (1.0 - decay)
        else:
            self.speed = mean = speed_target
        yaw_rate = mean * math.tan(servo_mean * self.linkage) / self.wheelbase * a.yaw_rate_scale + yaw_noise
        return mean, yaw_rate


# -- sensing ---------------------------------------------------------------------------------------------------
class PoseHistory:
    """The car's poses over the last `span` seconds at substep boundaries, linearly interpolated."""

    def __init__(self, span: float):
        self.span = span
        self.times: list[float] = []
        self.poses: list[tuple[float, float, float]] = []

    def restart(self, time: float, pose: tuple[float, float, float]) -> None:
        self.times, self.poses = [time], [pose]

    def add(self, time: float, pose: tuple[float, float, float]) -> None:
        self.times.append(time)
        self.poses.append(pose)
        while len(self.times) > 2 and self.times[1] < time - self.span:
            del self.times[0], self.poses[0]

    def at(self, t: float) -> tuple[float, float, float]:
        times = self.times
        if t <= times[0]:
            return self.poses[0]
        i = len(times) - 1
        while times[i - 1] > t:
            i -= 1
        if t >= times[i]:
            return self.poses[i]
        t0, t1 = times[i - 1], times[i]
        (x0, y0, w0), (x1, y1, w1) = self.poses[i - 1], self.poses[i]
        f = (t - t0) / (t1 - t0)
        dw = math.atan2(math.sin(w1 - w0), math.cos(w1 - w0))  # the short way round
        return x0 + f * (x1 - x0), y0 + f * (y1 - y0), w0 + f * dw


class Board:
    """The Octasonic's round-robin pings: which reading each channel holds at a time, and when it was captured."""

    def __init__(self, sensing: SensingFidelity, channels: tuple[int, ...], phase: float):
        self.s = sensing  # sampled
        self.channels = channels  # board channel of each sonar, in the World's sonar order
        self.phase = phase  # s, start time of slot 0 (the board does not start with the World's clock)
        self.slot_of = [-1 << 62] * len(channels)  # slot index of each sonar's held reading
        self.held = [math.nan] * len(channels)
        self.captured = [math.nan] * len(channels)  # s, capture time of each held reading
        self._reads = 0  # with ping_period 0 every read is a new ping of every channel

    def retime(self, sensing: SensingFidelity, now: float) -> None:
        """Take a new episode's sampled values at `now`: the slot sequence goes on at the new ping period (the
        phase moves so that `now` falls at the same point of the same slot), the held readings keep their values
        and capture times."""
        old, new = self.s.ping_period, sensing.ping_period
        if old > 0.0 and new > 0.0:
            self.phase = now - (now - self.phase) / old * new
        self.s = sensing

    @property
    def cycle(self) -> float:
        return self.s.ping_period * self.s.board_channels

    def slots(self, now: float) -> list[int]:
        """For each sonar, the index of its channel's latest slot finished by `now`."""
        period, n = self.s.ping_period, self.s.board_channels
        if period <= 0.0:
            self._reads += 1
            return [self._reads] * len(self.channels)
        last = math.floor((now - self.phase) / period + 1e-9) - 1  # the latest finished slot
        return [last - (last - c) % n for c in self.channels]

    def capture_time(self, slot: int, now: float) -> float:
        return now if self.s.ping_period <= 0.0 else self.phase + slot * self.s.ping_period


def measure_ping(distance: float, normal: float, crosstalk: float, crosstalk_u: float, drop: float,
                 sensing: SensingFidelity, dropout: float, noise_std: float, min_range: float,
                 max_range: float) -> float:
    """One ping's reading (m, REP 117) of a true distance, from pre-drawn randomness (normal, three uniforms)."""
    if drop < dropout:
        return math.nan
    if crosstalk < sensing.crosstalk_probability:
        d = min_range + crosstalk_u * (sensing.crosstalk_max_range - min_range)
    elif math.isfinite(distance):
        d = distance + normal * noise_std
    else:
        return distance
    cm = math.floor(d * 100.0 + 1e-9) if sensing.integer_cm else round(d * 100.0)
    r = cm / 100.0
    if r < min_range:
        return -math.inf
    if r >= max_range if sensing.integer_cm else r > max_range:  # the firmware's max_distance means no echo
        return math.inf
    return r
