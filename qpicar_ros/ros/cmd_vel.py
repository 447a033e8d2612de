"""Publishing `cmd_vel`: Twist by default, TwistStamped (stamped with the tick it answers) in lockstep graphs.

The lockstep simulator advances one control period per command. A plain Twist
cannot say which sonar set it answers, so one late or extra command would
start a second tick chain that never ends; a TwistStamped carries the stamp of
the sensor data it answers, and the sim takes exactly one command per tick
(the first one stamped with that tick's time) and counts the rest.
"""
from geometry_msgs.msg import Twist, TwistStamped

from qpicar_ros.core.layout import CMD_VEL_TOPIC


class CommandPublisher:
    """cmd_vel of a node; `stamped` (the node's use_stamped_cmd_vel, node_params.CmdVelParams) picks the type."""

    def __init__(self, node, stamped: bool, qos=10):
        self.stamped = stamped
        self._pub = node.create_publisher(TwistStamped if self.stamped else Twist, CMD_VEL_TOPIC, qos)

    def publish(self, linear_x: float, angular_z: float, answers_ns: int) -> None:
        """Command (linear.x, angular.z); `answers_ns` is the stamp of the sensor data it answers."""
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(answers_ns, 1_000_000_000)
            twist = msg.twist
        else:
            msg = twist = Twist()
        twist.linear.x, twist.angular.z = float(linear_x), float(angular_z)
        self._pub.publish(msg)

    def stop(self, answers_ns: int) -> None:
        self.publish(0.0, 0.0, answers_ns)
