"""A test node that plays the car: /clock, six Range publishers, and recorders of what comes back.

And counters of what a node under test did (messages handled, messages published, timer runs), so a
test waits for that event instead of for a fixed time, and can tell "published nothing" for certain.
"""
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, Float64MultiArray, Int32MultiArray

from qpicar_ros.core.layout import (
    CMD_VEL_TOPIC,
    CRASH_TOPIC,
    RECOVERY_ACTIVE_TOPIC,
    RECOVERY_END_TOPIC,
    SONAR_BY_NAME,
    SONAR_MAX_RANGE,
    SONAR_MIN_RANGE,
    SONAR_NAMES,
    SONAR_SET_TOPIC,
    STATE_TOPIC,
)
from qpicar_ros.ros.messages import SonarSetEncoder

SIM_TIME = [Parameter("use_sim_time", value=True)]
CLEAR = dict.fromkeys(SONAR_NAMES, 1.0)


def to_time(t: float) -> Time:
    sec = int(t)
    return Time(sec=sec, nanosec=round((t - sec) * 1e9))


class SonarRig(Node):
    def __init__(self, context):
        super().__init__("sonar_rig", context=context)
        self.clock_pub = self.create_publisher(Clock, "/clock", 1)
        self.range_pubs = {n: self.create_publisher(Range, SONAR_BY_NAME[n].topic, 10) for n in SONAR_NAMES}
        self.set_pub = self.create_publisher(Float64MultiArray, SONAR_SET_TOPIC, 10)
        self.states, self.cmds, self.crashes, self.active, self.diagnostics = [], [], [], [], []
        self.ends = []
        self.create_subscription(Int32MultiArray, STATE_TOPIC, self.states.append, 10)
        self.create_subscription(Twist, CMD_VEL_TOPIC, self.cmds.append, 10)
        self.create_subscription(Float64MultiArray, CRASH_TOPIC, self.crashes.append, 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(Bool, RECOVERY_ACTIVE_TOPIC, lambda m: self.active.append(m.data), latched)
        self.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.create_subscription(Float64MultiArray, RECOVERY_END_TOPIC, self.ends.append, 10)

    def publish_clock(self, t: float) -> None:
        self.clock_pub.publish(Clock(clock=to_time(t)))

    def publish_ranges(self, t: float, ranges: dict, stamps: dict | None = None) -> None:
        """One sonar set stamped `t`, as the sim sends it (the report's order, then the rear); with `stamps`,
        each reading stamped with its own (capture) time instead."""
        for name, value in ranges.items():
            msg = Range(radiation_type=Range.ULTRASOUND, field_of_view=0.52, min_range=SONAR_MIN_RANGE,
                        max_range=SONAR_MAX_RANGE, range=float(value))
            msg.header.stamp = to_time(t if stamps is None else stamps[name])
            msg.header.frame_id = SONAR_BY_NAME[name].frame_id
            self.range_pubs[name].publish(msg)

    def publish_set(self, t: float, stamps: dict, ranges: dict | None = None) -> None:
        """The `sonar/set` of the tick stamped `t`: each sonar's reading in it is the one stamped stamps[name];
        with `ranges`, the set carries those readings too (the sim's layout)."""
        encoder = SonarSetEncoder(readings=ranges is not None)
        captures = {name: round(stamp * 1e9) for name, stamp in stamps.items()}
        self.set_pub.publish(encoder.encode(round(t * 1e9), captures, ranges, (SONAR_MIN_RANGE, SONAR_MAX_RANGE)))

    def connected(self, *topics, sonars=SONAR_NAMES) -> bool:
        """The `sonars` publishers have a subscriber, and every one of `topics` a publisher."""
        return all(self.range_pubs[n].get_subscription_count() > 0 for n in sonars) and all(
            self.count_publishers(topic) > 0 for topic in topics)


class Calls:
    """How many times a node under test has run some callbacks (counted when they return) or published."""

    def __init__(self, targets):
        """targets: (object, attribute) pairs whose callable attribute is wrapped with the counter."""
        if not targets:
            raise ValueError("nothing to count")
        self.count = 0
        for obj, attribute in targets:
            setattr(obj, attribute, self._counted(getattr(obj, attribute)))

    def _counted(self, fn):
        def counted(*args, **kwargs):  # one positional argument: rclpy calls a subscription with the message only
            try:
                return fn(*args, **kwargs)
            finally:
                self.count += 1

        return counted


def handled(node: Node, *topics: str) -> Calls:
    """Messages `node` has handled on any of `topics` (its subscription callbacks returned)."""
    names = {node.resolve_topic_name(t) for t in topics}
    return Calls([(sub, "callback") for sub in node.subscriptions if sub.topic_name in names])


def published(node: Node, topic: str) -> Calls:
    """Messages `node` has published on `topic`."""
    name = node.resolve_topic_name(topic)
    return Calls([(pub, "publish") for pub in node.publishers if pub.topic_name == name])


def timer_runs(node: Node, period: float) -> Calls:
    """Runs of `node`'s timers of this period (s)."""
    return Calls([(timer, "callback") for timer in node.timers if timer.timer_period_ns == round(period * 1e9)])
