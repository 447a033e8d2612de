"""The discretiser node: six sonars in, the report's learning state out on `state` (msg_notes/discretiser.md).

Thin wiring of qpicar_ros.discretise: SonarInput validates (REP 117), counts
and watches for stale sensors; levels/is_crash make the state. While any
sonar is stale the node publishes no state and a zero Twist every
`stale_check_period`, so the car never drives blind.
"""
import dataclasses

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import Range
from std_msgs.msg import Int32MultiArray

from qpicar_ros.command import CommandPublisher
from qpicar_ros.discretise import SonarInput, Thresholds, is_crash, levels
from qpicar_ros.layout import SONAR_BY_NAME, SONAR_NAMES, STATE_SENSORS, STATE_TOPIC
from qpicar_ros.messages import StateRecord, encode_state, stamp_ns
from qpicar_ros.node_runner import spin
from qpicar_ros.params import declare

LOG_THROTTLE_SEC = 5.0
# (parameter, Thresholds field, description, low, high); shared with the recovery node.
THRESHOLD_PARAMS = (
    ("crash_distance", "crash", "level -1 (crash) at or below this distance, m", 0.01, 2.55),
    ("near_distance", "near", "level 0 at or below this distance, m", 0.01, 2.55),
    ("far_distance", "far", "level 1 at or below this distance, level 2 above, m", 0.01, 2.55),
    ("corner_margin", "corner_margin", "a diagonal crashes at crash_distance minus this, m", 0.0, 1.0),
)


def declare_fields(node: Node, defaults, specs, read_only: bool = False) -> dict:
    """Declare one parameter per (parameter, field, description, low, high), defaulting to `defaults`' field.

    Returns {field: value}, ready for the dataclass of `defaults`.
    """
    return {field: declare(node, param, getattr(defaults, field), description, low=low, high=high,
                           read_only=read_only)
            for param, field, description, low, high in specs}


def declare_thresholds(node: Node, read_only: bool = False) -> Thresholds:
    """Declare the crash/level distances on `node` and validate them (ValueError when not ascending)."""
    return Thresholds(**declare_fields(node, Thresholds(), THRESHOLD_PARAMS, read_only))


def thresholds_with(current: Thresholds, params) -> Thresholds:
    """`current` with the threshold parameters among `params` applied; raises ValueError when invalid."""
    field_of = {param: field for param, field, *_ in THRESHOLD_PARAMS}
    changes = {field_of[p.name]: float(p.value) for p in params if p.name in field_of}
    return dataclasses.replace(current, **changes)


def sonar_subscriptions(node: Node, names, callback) -> list:
    """Subscribe the sonars `names` (reliable, keep last 10); `callback(name, msg)`."""
    return [
        node.create_subscription(Range, SONAR_BY_NAME[name].topic, lambda msg, n=name: callback(n, msg), 10)
        for name in names
    ]


class DiscretiserNode(Node):
    def __init__(self, **kwargs):
        super().__init__("discretiser", **kwargs)
        self.thresholds = declare_thresholds(self)
        stale_timeout = declare(self, "stale_timeout", 0.5,
                                "a sonar without a valid reading for longer than this (s, ROS time) is stale",
                                low=0.01, high=60.0, read_only=True)
        check_period = declare(self, "stale_check_period", 0.1,
                               "period of the stale check and of the zero Twist while stale (s, ROS time)",
                               low=0.01, high=10.0, read_only=True)
        diagnostics_period = declare(self, "diagnostics_period", 1.0, "period of /diagnostics (s, ROS time)",
                                     low=0.1, high=60.0, read_only=True)
        self.add_on_set_parameters_callback(self._check_thresholds)
        self.add_post_set_parameters_callback(self._apply_thresholds)

        self.input = SonarInput(STATE_SENSORS, SONAR_NAMES, stale_timeout)
        self.states_published = 0
        self.stale_stops = 0
        self.state_pub = self.create_publisher(Int32MultiArray, STATE_TOPIC, 10)
        self.commands = CommandPublisher(self)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._subs = sonar_subscriptions(self, SONAR_NAMES, self._on_range)
        self.create_timer(check_period, self._check_stale)
        self.create_timer(diagnostics_period, self._publish_diagnostics)
        th = self.thresholds
        self.get_logger().info(f"levels at {th.crash}/{th.near}/{th.far} m, corner margin {th.corner_margin} m, "
                               f"stale after {stale_timeout} s")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_range(self, name: str, msg: Range) -> None:
        now = self._now()
        if not self.input.reading(name, msg.range, msg.min_range, msg.max_range, stamp_ns(msg), now):
            self.get_logger().warning(
                f"sonar/{name}: invalid reading {msg.range} (valid: [{msg.min_range}, {msg.max_range}] or +-inf); "
                f"{self.input.health[name].invalid} so far, not used", throttle_duration_sec=LOG_THROTTLE_SEC)
        fresh = self.input.take_fresh(now)
        if fresh is None:
            return
        ranges, newest_ns = fresh
        sec, nanosec = divmod(newest_ns, 1_000_000_000)
        record = StateRecord(levels(ranges, self.thresholds), is_crash(ranges, self.thresholds), sec, nanosec)
        self.state_pub.publish(encode_state(record))
        self.states_published += 1

    def _check_stale(self) -> None:
        stale = self.input.stale(self._now())
        if not stale:
            return
        # Only while stale: with fresh data the agent or recovery owns the tick's one command.
        self.commands.stop(self.get_clock().now().nanoseconds)
        self.stale_stops += 1
        self.get_logger().warning(f"stale sonars {', '.join(stale)}: no state, stopping the car",
                                  throttle_duration_sec=LOG_THROTTLE_SEC)

    def _publish_diagnostics(self) -> None:
        now = self._now()
        stale = set(self.input.stale(now))
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for name, health in self.input.health.items():
            if name in stale:
                level, message = DiagnosticStatus.ERROR, "stale: no valid reading"
            elif health.invalid:
                level, message = DiagnosticStatus.WARN, "invalid readings seen"
            else:
                level, message = DiagnosticStatus.OK, "ok"
            array.status.append(DiagnosticStatus(
                level=level, name=f"{self.get_name()}: sonar/{name}", message=message,
                hardware_id=SONAR_BY_NAME[name].frame_id, values=_key_values(
                    valid=health.valid, invalid=health.invalid, last_range=health.last_value,
                    age_s=round(self.input.age(name, now), 3)),
            ))
        array.status.append(DiagnosticStatus(
            level=DiagnosticStatus.ERROR if stale else DiagnosticStatus.OK, name=f"{self.get_name()}: state",
            message="stale sonars: stopping the car" if stale else "publishing states",
            values=_key_values(states_published=self.states_published, stale_stops=self.stale_stops),
        ))
        self.diag_pub.publish(array)

    def _check_thresholds(self, params) -> SetParametersResult:
        try:
            thresholds_with(self.thresholds, params)
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_thresholds(self, params) -> None:
        self.thresholds = thresholds_with(self.thresholds, params)


def _key_values(**values) -> list[KeyValue]:
    return [KeyValue(key=k, value=str(v)) for k, v in values.items()]


def main(args=None):
    spin(DiscretiserNode, args)
