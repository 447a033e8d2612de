"""Bicycle (Ackermann) model shared by the simulator, the agent and the hardware driver.

Twist follows REP 103: linear.x is the speed (m/s, negative = reverse) and
angular.z the yaw rate (rad/s, positive = counter-clockwise = left). A
front-steered car with wheelbase L turns at yaw rate v * tan(delta) / L, so a
Twist maps to a steering angle delta = atan(L * omega / v), clipped to the
servo's limit.
"""
import math
from dataclasses import dataclass

from qpicar_ros.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT


@dataclass(frozen=True)
class CarModel:
    wheelbase: float = 0.14  # m
    max_steering: float = math.radians(45.0)  # rad, either side of straight
    forward_speed: float = 0.25  # m/s, the speed of every learning action
    reverse_speed: float = 0.25  # m/s (magnitude), the recovery reverse: the same 65 % PWM as forward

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
