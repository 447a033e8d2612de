"""Publishing `cmd_vel`: Twist by default, TwistStamped (stamped with the tick it answers) in lockstep graphs.

The lockstep simulator advances one control period per command. A plain Twist
cannot say which sonar set it answers, so one late or extra command would
start a second tick chain that never ends; a TwistStamped carries the stamp of
the sensor data it answers, and the sim takes exactly one command per tick
(the first one stamped with that tick's time) and counts the rest.
"""
from geometry_msgs.msg import Twist, TwistStamped

from qpicar_ros.layout import CMD_VEL_TOPIC
from qpicar_ros.ros_wiring import declare

STAMPED_PARAM = "use_stamped_cmd_vel"
STAMPED_DESCRIPTION = "cmd_vel is geometry_msgs/TwistStamped, stamped with the sensor time it answers"


def declare_stamped(node) -> bool:
    return declare(node, STAMPED_PARAM, False, STAMPED_DESCRIPTION, read_only=True)


class CommandPublisher:
    """cmd_vel of a node; `use_stamped_cmd_vel` (declared here) picks the message type."""

    def __init__(self, node, qos=10):
        self.stamped = declare_stamped(node)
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
