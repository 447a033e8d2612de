"""Bicycle (Ackermann) model shared by the simulator, the agent and the hardware driver.

Twist follows REP 103: linear.x is the speed (m/s, negative = reverse) and
angular.z the yaw rate (rad/s, positive = counter-clockwise = left). A
front-steered car with wheelbase L turns at yaw rate v * tan(delta) / L, so a
Twist maps to a steering angle delta = atan(L * omega / v), clipped to the
servo's limit.

The car model is one parameter group (qpicar_ros/core/params.py): the sim, the
agent, the recovery and the hardware driver all declare these four parameters
with the same names, descriptions and ranges, so `wheelbase:=` or
`max_steering:=` set graph-wide reaches every one of them (test/test_params.py).
"""
import math
from dataclasses import dataclass

from qpicar_ros.core import params
from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT


@dataclass(frozen=True)
class CarModel:
    wheelbase: float = params.field(0.14, "wheelbase of the car's bicycle model, m", low=0.01, high=1.0)
    # 1.2 rad (69 deg) is beyond the servo's mechanical travel either side of the report's 86.86 deg straight.
    max_steering: float = params.field(math.radians(45.0), "steering limit either side of straight, rad: a turn "
                                       "action and a turned recovery step steer this far", low=0.01, high=1.2)
    forward_speed: float = params.field(0.25, "speed of every learning action, m/s", low=0.01, high=2.0)
    # The recovery reverse runs at the same 65 % PWM as forward.
    reverse_speed: float = params.field(0.25, "speed of the recovery reverse (magnitude), m/s", low=0.01, high=2.0)

    def steering_from_twist(self, linear_x: float, angular_z: float) -> float:
        """Steering angle (rad, positive = left) that gives `angular_z` at `linear_x`."""
        if abs(linear_x) < 1e-6:
            # Standing still: a yaw rate cannot be reached; steer toward its sign.
            return math.copysign(self.max_steering, angular_z) if angular_z else 0.0
        steering = math.atan(self.wheelbase * angular_z / linear_x)
        return max(-self.max_steering, min(self.max_steering, steering))

    def yaw_rate(self, linear_x: float, steering: float) -> float:
        """Yaw rate (rad/s) of the car at speed `linear_x` with steering `steering`."""
        return linear_x * math.tan(steering) / self.wheelbase

    def twist_for(self, linear_x: float, steering: float) -> tuple[float, float]:
        """(linear.x, angular.z) of a Twist that commands `steering` at `linear_x`."""
        return linear_x, self.yaw_rate(linear_x, steering)

    def action_twist(self, action: int) -> tuple[float, float]:
        """(linear.x, angular.z) for a learning action: forward at full left, straight or full right."""
        steering = {ACTION_LEFT: self.max_steering, ACTION_FORWARD: 0.0, ACTION_RIGHT: -self.max_steering}[action]
        return self.twist_for(self.forward_speed, steering)


def wheel_angle_from_circle(diameter: float, wheelbase: float, offset: float = 0.0) -> float:
    """The front wheels' angle (rad) of a car that drove a circle of `diameter` (m) at a fixed steering.

    In the bicycle model the rear axle's midpoint runs on a circle of radius R = wheelbase / tan(angle), so
    angle = atan(2 wheelbase / D). `offset` is how far ahead of the rear axle (m, on the car's centre line) the
    point lies whose circle was measured (0: the rear axle's midpoint, e.g. the mean of the two rear tyres'
    circles); such a point runs on sqrt(R^2 + offset^2). `qpicar hardware-check --wheel-angle-recipe`.
    """
    if not (diameter > 0.0 and wheelbase > 0.0):
        raise ValueError(f"diameter and wheelbase must be positive (m), got {diameter}, {wheelbase}")
    radius = diameter / 2.0
    if radius <= abs(offset):
        raise ValueError(f"a circle of diameter {diameter} m cannot pass {offset} m ahead of the rear axle")
    return math.atan(wheelbase / math.sqrt(radius * radius - offset * offset))
