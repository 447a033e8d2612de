"""The crash-recovery node: the report's crash rule and random reverse (msg_notes/recovery.md).

Thin wiring of qpicar_ros.recovery.RecoveryController: one tick per fresh
set of the front, diagonal and rear sonars, on the node clock (ROS time, so
simulated seconds with use_sim_time). Every crash is appended to the crash
log before the event is published.
"""
from rclpy.node import Node
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, Float64MultiArray

from qpicar_ros.cmd_vel import CommandPublisher
from qpicar_ros.crashlog import CrashLogWriter
from qpicar_ros.layout import CRASH_TOPIC, RECOVERY_ACTIVE_TOPIC, RECOVERY_END_TOPIC, RECOVERY_SENSORS
from qpicar_ros.messages import RecoveryEnd, encode_record, stamp_ns
from qpicar_ros.node_params import RecoveryParams
from qpicar_ros.node_runner import spin
from qpicar_ros.paths import CRASH_LOG_NAME, in_data_dir
from qpicar_ros.recovery import RecoveryController, RecoveryStep
from qpicar_ros.ros_wiring import (
    LATCHED,
    LOG_THROTTLE_SEC,
    declare_params,
    sonar_subscriptions,
)
from qpicar_ros.sonar_input import SonarInput


class RecoveryNode(Node):
    PARAMETERS = (RecoveryParams,)

    def __init__(self, **kwargs):
        super().__init__("recovery", **kwargs)
        config = declare_params(self, RecoveryParams)
        self.car = config.recovery.car
        self.writer = CrashLogWriter(in_data_dir(config.crash_log, CRASH_LOG_NAME))
        self.controller = RecoveryController(config.recovery, seed=config.seed,
                                             first_episode=self.writer.last_episode + 1)
        self.input = SonarInput(RECOVERY_SENSORS, RECOVERY_SENSORS, config.stale_timeout)
        self.log_failures = 0
        self.crash_pub = self.create_publisher(Float64MultiArray, CRASH_TOPIC, 10)
        self.active_pub = self.create_publisher(Bool, RECOVERY_ACTIVE_TOPIC, LATCHED)
        self.end_pub = self.create_publisher(Float64MultiArray, RECOVERY_END_TOPIC, 10)
        self.commands = CommandPublisher(self, config.cmd_vel.use_stamped_cmd_vel)
        self._subs = sonar_subscriptions(self, RECOVERY_SENSORS, self._on_range)
        self.active_pub.publish(Bool(data=False))
        self.announced_active = False
        self.get_logger().info(f"crash log {self.writer.path}, next episode {self.controller.episode}")

    def _on_range(self, name: str, msg: Range) -> None:
        now = self.get_clock().now().nanoseconds * 1e-9
        if not self.input.reading(name, msg.range, msg.min_range, msg.max_range, stamp_ns(msg), now):
            self.get_logger().warning(f"sonar/{name}: invalid reading {msg.range}, not used",
                                      throttle_duration_sec=LOG_THROTTLE_SEC)
        fresh = self.input.take_fresh(now)
        if fresh is not None:
            ranges, set_ns = fresh
            # The set's stamp dates the tick: this node's /clock may lag the sonars by ticks in lockstep, and
            # mixing the two would make time run backwards (which the controller takes for a restarted
            # simulator). Only a driver that does not stamp its readings leaves the clock to date them.
            tick_time = set_ns * 1e-9 if set_ns > 0 else now
            self._publish(self.controller.tick(tick_time, ranges), set_ns)

    def _publish(self, step: RecoveryStep, set_ns: int) -> None:
        if step.crash is not None:
            self._log_crash(step)
            self.crash_pub.publish(encode_record(step.crash))
        if step.ended:
            # Stamped, unlike the Bool: the agent answers only states sensed after this set.
            sec, nanosec = divmod(set_ns, 1_000_000_000)
            self.end_pub.publish(encode_record(RecoveryEnd(self.controller.episode, sec, nanosec)))
        if step.active != self.announced_active:
            # Before the command: the state the last stop produces must find the agent out of recovery.
            self.active_pub.publish(Bool(data=step.active))
            self.announced_active = step.active
        if step.command is not None:
            self.commands.publish(*step.command, set_ns)

    def _log_crash(self, step: RecoveryStep) -> None:
        crash = step.crash
        self.get_logger().info(
            f"crash: episode {crash.episode} ended at {crash.crash_time:.2f} s after {crash.duration:.2f} s")
        try:
            self.writer.append(step.episode_start, crash.crash_time, crash.episode)
        except OSError as err:  # a full disk must not stop the recovery
            self.log_failures += 1
            self.get_logger().error(f"crash log {self.writer.path}: {err} ({self.log_failures} rows lost)")


def main(args=None):
    spin(RecoveryNode, args)
