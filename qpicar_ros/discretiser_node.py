"""The discretiser node: six sonars in, the report's learning state out on `state` (msg_notes/discretiser.md).

Thin wiring of qpicar_ros.discretise: SonarInput validates (REP 117), counts
and watches for stale sensors; levels/is_crash make the state. While any
sonar is stale the node publishes no state and a zero Twist every
`stale_check_period`, so the car never drives blind.
"""
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import Range
from std_msgs.msg import Int32MultiArray

from qpicar_ros.cmd_vel import CommandPublisher
from qpicar_ros.discretise import is_crash, levels
from qpicar_ros.layout import SONAR_BY_NAME, SONAR_NAMES, STATE_SENSORS, STATE_TOPIC
from qpicar_ros.messages import StateRecord, encode_state, stamp_ns
from qpicar_ros.node_runner import spin
from qpicar_ros.ros_wiring import (
    ERROR,
    LOG_THROTTLE_SEC,
    OK,
    WARN,
    Diagnostics,
    declare,
    declare_thresholds,
    diagnostic_status,
    sonar_subscriptions,
    thresholds_with,
)
from qpicar_ros.sonar_input import SonarInput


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
        self.diagnostics = Diagnostics(self)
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
        statuses = []
        for name, health in self.input.health.items():
            if name in stale:
                level, message = ERROR, "stale: no valid reading"
            elif health.invalid:
                level, message = WARN, "invalid readings seen"
            else:
                level, message = OK, "ok"
            statuses.append(diagnostic_status(
                f"{self.get_name()}: sonar/{name}", level, message, {
                    "valid": health.valid, "invalid": health.invalid, "last_range": health.last_value,
                    "age_s": round(self.input.age(name, now), 3)}, hardware_id=SONAR_BY_NAME[name].frame_id))
        statuses.append(diagnostic_status(
            f"{self.get_name()}: state", ERROR if stale else OK,
            "stale sonars: stopping the car" if stale else "publishing states",
            {"states_published": self.states_published, "stale_stops": self.stale_stops}))
        self.diagnostics.publish(statuses)

    def _check_thresholds(self, params) -> SetParametersResult:
        try:
            thresholds_with(self.thresholds, params)
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_thresholds(self, params) -> None:
        self.thresholds = thresholds_with(self.thresholds, params)


def main(args=None):
    spin(DiscretiserNode, args)
