"""A listener the experiment puts into a training graph's domain: sim clock (sim/odom's stamps), crashes, progress,
and the driving (sim/odom poses, cmd_vel actions: sim_bridge.reports.driving_metrics.DrivingLog) for the metrics and
pictures.

It only subscribes, so it never takes part in the lockstep tick protocol
(msg_notes/topics.md); the experiment reads its fields between spins.
"""
import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from qpicar_ros.core.layout import CMD_VEL_TOPIC, CRASH_TOPIC, ODOM_TOPIC, PROGRESS_TOPIC, SONAR_SET_TOPIC, STATE_TOPIC
from qpicar_ros.ros.messages import CrashEvent, Progress, decode_record
from sim_bridge.reports.driving_metrics import DrivingLog


class RunMonitorNode(Node):
    def __init__(self, **kwargs):
        super().__init__("experiment_monitor", **kwargs)
        self.sim_time = 0.0  # s, the latest sim/odom's stamp: the tick's time
        self.crashes: list[CrashEvent] = []
        self.progress: Progress | None = None
        self.bad_messages = 0
        self.lockstep: dict[str, int] = {}  # the sim's timeout_ticks and stale_commands (its /diagnostics, 1 Hz)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.create_subscription(Float64MultiArray, CRASH_TOPIC, self._on_crash, 10)
        self.create_subscription(Float64MultiArray, PROGRESS_TOPIC, self._on_progress, 10)
        self.driving = DrivingLog()
        # The sim graph's commands are stamped (use_stamped_cmd_vel); a late one the sim drops is counted here too.
        # sim/odom (every tick, stamped with the tick's time) is the clock too: a /clock reader more would cost
        # the sim one more delivery per tick (issue 23).
        self.create_subscription(Odometry, ODOM_TOPIC, self._on_odom, 100)
        self.create_subscription(TwistStamped, CMD_VEL_TOPIC, self._on_cmd_vel, 100)

    @property
    def mean_duration(self) -> float:
        """Mean crash-free duration over every crash so far (Table 1's metric), NaN before the first."""
        if not self.crashes:
            return math.nan
        return sum(c.duration for c in self.crashes) / len(self.crashes)

    def listeners_ready(self, nodes: int) -> bool:
        """True once `nodes` nodes (discretiser, recovery, agent) listen on the graph's topics.

        Discovery counts: the agent subscribes `state`, the discretiser and recovery `sonar/set`,
        and all of them publish `cmd_vel` (the discretiser's stale stop, the recovery, the agent).
        """
        return (self.count_publishers(CMD_VEL_TOPIC) >= nodes and self.count_subscribers(STATE_TOPIC) >= 1
                and self.count_subscribers(SONAR_SET_TOPIC) >= 2)

    def foreign_nodes(self) -> list[str]:
        """Names of the other nodes in this domain (before a graph starts: someone else's)."""
        return [f"{ns.rstrip('/')}/{name}" for name, ns in self.get_node_names_and_namespaces()
                if name != self.get_name()]

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "sim: world":
                values = {kv.key: kv.value for kv in status.values}
                self.lockstep = {k: int(values[k]) for k in ("ticks", "timeout_ticks", "stale_commands") if k in values}

    def _on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.sim_time = max(self.sim_time, t)
        self.driving.pose(t, p.x, p.y, 2.0 * math.atan2(q.z, q.w))

    def _on_cmd_vel(self, msg: TwistStamped) -> None:
        self.driving.command(msg.twist.linear.x, msg.twist.angular.z)

    def _on_crash(self, msg: Float64MultiArray) -> None:
        try:
            self.crashes.append(decode_record(CrashEvent, msg))
            self.driving.crash(self.crashes[-1].crash_time)
        except ValueError as err:
            self._bad(err)

    def _on_progress(self, msg: Float64MultiArray) -> None:
        try:
            self.progress = decode_record(Progress, msg)
        except ValueError as err:
            self._bad(err)

    def _bad(self, err: Exception) -> None:
        self.bad_messages += 1
        self.get_logger().warning(f"ignored a malformed message: {err}", throttle_duration_sec=5.0)
