"""The crash-recovery node: the report's crash rule and random reverse (msg_notes/recovery.md).

Thin wiring of the recovery's part of the tick (qpicar_ros.core.tick.RecoverySide
around qpicar_ros.core.recovery.RecoveryController): one tick per fresh set of the
front, diagonal and rear sonars, on the node clock (ROS time, so
simulated seconds with use_sim_time). Every crash is appended to the crash
log before the event is published.
"""
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool, Float64MultiArray

from qpicar_ros.core import params
from qpicar_ros.core.crashlog import CrashLogWriter
from qpicar_ros.core.file_lock import FileLock
from qpicar_ros.core.layout import (
    CRASH_TOPIC,
    RECOVERY_ACTIVE_TOPIC,
    RECOVERY_END_TOPIC,
    RECOVERY_SENSORS,
    SONAR_BY_NAME,
    SONAR_SET_TOPIC,
)
from qpicar_ros.core.node_params import RecoveryParams
from qpicar_ros.core.paths import CRASH_LOG_NAME, in_data_dir
from qpicar_ros.core.recovery import RecoveryController
from qpicar_ros.core.tick import RecoverySide
from qpicar_ros.ros.cmd_vel import CommandPublisher
from qpicar_ros.ros.messages import encode_record
from qpicar_ros.ros.node_runner import spin
from qpicar_ros.ros.ros_wiring import (
    ERROR,
    LATCHED,
    OK,
    WARN,
    Diagnostics,
    SonarFeed,
    declare_params,
    diagnostic_status,
    publishers_status,
    sonar_statuses,
    with_lease,
)


class RecoveryNode(Node):
    PARAMETERS = (RecoveryParams,)

    def __init__(self, **kwargs):
        super().__init__("recovery", **kwargs)
        config = declare_params(self, RecoveryParams)
        self.car = config.recovery.car
        log_path = in_data_dir(config.crash_log, CRASH_LOG_NAME)
        self.lock = FileLock(log_path, "recovery")  # one graph per crash log: FileInUseError refuses the start
        try:
            self.writer = CrashLogWriter(log_path)
        except BaseException:
            self.lock.release()
            raise
        self.controller = RecoveryController(config.recovery, seed=config.seed,
                                             first_episode=self.writer.last_episode + 1)
        # The recovery's part of the tick (qpicar_ros.core.tick): sets of front, diagonals and rear, the crash log.
        self.tick = RecoverySide(self.controller, config.stale_timeout, self.writer,
                                 **params.values(config.sonar_trust))
        self.input = self.tick.input
        self.crash_pub = self.create_publisher(Float64MultiArray, CRASH_TOPIC, 10)
        # With a liveliness lease: the agent hears within it that this process is gone (liveliness.LivelinessWatch).
        self.active_pub = self.create_publisher(Bool, RECOVERY_ACTIVE_TOPIC, with_lease(LATCHED))
        self.end_pub = self.create_publisher(Float64MultiArray, RECOVERY_END_TOPIC, 10)
        self.commands = CommandPublisher(self, config.cmd_vel.use_stamped_cmd_vel)
        self.sonars = SonarFeed(self, self.input, RECOVERY_SENSORS, self._now, self._tick, config.readings_from_set)
        self.diagnostics = Diagnostics(self)
        # A wall timer: a stalled /clock must not silence the diagnostics that would say so.
        self.create_timer(config.diagnostics_period, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.active_pub.publish(Bool(data=False))
        self.get_logger().info(f"crash log {self.writer.path}, next episode {self.controller.episode}")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _tick(self, now: float) -> None:
        """A recovery tick when a fresh set is complete."""
        tick = self.tick.take(now)
        if tick is None:
            return
        if tick.step.crash is not None:
            crash = tick.step.crash
            self.get_logger().info(
                f"crash: episode {crash.episode} ended at {crash.crash_time:.2f} s after {crash.duration:.2f} s")
        if tick.log_error is not None:
            # The row is kept in memory and retried with the next one (CrashLogWriter): nothing is lost yet.
            self.get_logger().error(f"{tick.log_error} ({self.writer.write_failures} failed write(s) so far)")
        RecoverySide.deliver(tick, self)

    @property
    def log_failures(self) -> int:
        return self.tick.log_failures

    def crash_log_status(self):
        writer = self.writer
        pending, failures = writer.pending_rows, writer.write_failures
        if pending:
            level, message = ERROR, f"{pending} crash-log row(s) not on disk, kept in memory and retried"
        elif failures:
            level, message = WARN, f"{failures} failed write(s), every row written since"
        else:
            level, message = OK, "every row on disk"
        return diagnostic_status(f"{self.get_name()}: crash log", level, message, {
            "path": writer.path, "rows_written": writer.rows_written, "pending_rows": pending,
            "write_failures": failures, "episode": self.controller.episode,
            "recovering": self.tick.announced_active})

    def _publish_diagnostics(self) -> None:
        now = self._now()
        self.diagnostics.publish([
            self.crash_log_status(), *sonar_statuses(self, self.input, now),
            self.sonars.status(),
            publishers_status(self, [*(SONAR_BY_NAME[name].topic for name in RECOVERY_SENSORS), SONAR_SET_TOPIC])])

    def destroy_node(self):
        self.lock.release()
        super().destroy_node()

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
