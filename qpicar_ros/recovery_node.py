"""The crash-recovery node: the report's crash rule and random reverse (msg_notes/recovery.md).

Thin wiring of the recovery's part of the tick (qpicar_ros.tick.RecoverySide
around qpicar_ros.recovery.RecoveryController): one tick per fresh set of the
front, diagonal and rear sonars, on the node clock (ROS time, so
simulated seconds with use_sim_time). Every crash is appended to the crash
log before the event is published.
"""
from rclpy.node import Node
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, Float64MultiArray

from qpicar_ros.cmd_vel import CommandPublisher
from qpicar_ros.crashlog import CrashLogWriter
from qpicar_ros.layout import CRASH_TOPIC, RECOVERY_ACTIVE_TOPIC, RECOVERY_END_TOPIC, RECOVERY_SENSORS
from qpicar_ros.messages import encode_record, stamp_ns
from qpicar_ros.node_params import RecoveryParams
from qpicar_ros.node_runner import spin
from qpicar_ros.paths import CRASH_LOG_NAME, in_data_dir
from qpicar_ros.recovery import RecoveryController
from qpicar_ros.ros_wiring import (
    LATCHED,
    LOG_THROTTLE_SEC,
    declare_params,
    sonar_subscriptions,
)
from qpicar_ros.tick import RecoverySide


class RecoveryNode(Node):
    PARAMETERS = (RecoveryParams,)

    def __init__(self, **kwargs):
        super().__init__("recovery", **kwargs)
        config = declare_params(self, RecoveryParams)
        self.car = config.recovery.car
        self.writer = CrashLogWriter(in_data_dir(config.crash_log, CRASH_LOG_NAME))
        self.controller = RecoveryController(config.recovery, seed=config.seed,
                                             first_episode=self.writer.last_episode + 1)
        # The recovery's part of the tick (qpicar_ros.tick): sets of front, diagonals and rear, the crash log.
        self.tick = RecoverySide(self.controller, config.stale_timeout, self.writer)
        self.input = self.tick.input
        self.crash_pub = self.create_publisher(Float64MultiArray, CRASH_TOPIC, 10)
        self.active_pub = self.create_publisher(Bool, RECOVERY_ACTIVE_TOPIC, LATCHED)
        self.end_pub = self.create_publisher(Float64MultiArray, RECOVERY_END_TOPIC, 10)
        self.commands = CommandPublisher(self, config.cmd_vel.use_stamped_cmd_vel)
        self._subs = sonar_subscriptions(self, RECOVERY_SENSORS, self._on_range)
        self.active_pub.publish(Bool(data=False))
        self.get_logger().info(f"crash log {self.writer.path}, next episode {self.controller.episode}")

    def _on_range(self, name: str, msg: Range) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if not self.input.reading(name, msg.range, msg.min_range, msg.max_range, stamp_ns(msg), now):
            self.get_logger().warning(f"sonar/{name}: invalid reading {msg.range}, not used",
                                      throttle_duration_sec=LOG_THROTTLE_SEC)
        tick = self.tick.take(now)
        if tick is None:
            return
        if tick.step.crash is not None:
            crash = tick.step.crash
            self.get_logger().info(
                f"crash: episode {crash.episode} ended at {crash.crash_time:.2f} s after {crash.duration:.2f} s")
        if tick.log_error is not None:
            self.get_logger().error(f"crash log {self.writer.path}: {tick.log_error} ({self.log_failures} rows lost)")
        RecoverySide.deliver(tick, self)

    @property
    def log_failures(self) -> int:
        return self.tick.log_failures

    # --- the tick's outputs, published in the order RecoverySide.deliver calls them ---------------------------

    def crash(self, event) -> None:
        self.crash_pub.publish(encode_record(event))

    def end(self, end) -> None:
        self.end_pub.publish(encode_record(end))

    def active(self, active: bool) -> None:
        self.active_pub.publish(Bool(data=active))

    def command(self, linear_x: float, angular_z: float, answers_ns: int) -> None:
        self.commands.publish(linear_x, angular_z, answers_ns)


def main(args=None):
    spin(RecoveryNode, args)
