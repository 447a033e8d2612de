"""The agent node: learning states in, one Twist per state out (msg_notes/agent.md).

Thin wiring of qpicar_ros.learning.agent.AgentCore, following the tick protocol of
msg_notes/topics.md: one `cmd_vel` per non-crash state while recovery is not active, silent
on crash states (the core learns them as terminal) and during recovery. The command is
published before the transition is learned, so learning never delays it.
"""
import math
import time
from collections import deque

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Bool, Float64MultiArray, Int32MultiArray

from qpicar_ros.core.file_lock import FileLock
from qpicar_ros.core.layout import (
    CRASH_TOPIC,
    PROGRESS_TOPIC,
    RECOVERY_ACTIVE_TOPIC,
    RECOVERY_END_TOPIC,
    STATE_TOPIC,
)
from qpicar_ros.core.node_params import AgentNodeParams
from qpicar_ros.core.paths import checkpoint_file, refuse_unwritable
from qpicar_ros.core.tick import AgentSide
from qpicar_ros.learning.agent import (
    AgentConfig,
    default_checkpoint_name,
    load_or_create,
)
from qpicar_ros.learning.checkpoint import CheckpointError
from qpicar_ros.learning.scalar_log import EpisodeScalars, ScalarLogger
from qpicar_ros.ros.agent_readings import AgentReadings
from qpicar_ros.ros.cmd_vel import CommandPublisher
from qpicar_ros.ros.messages import (
    CrashEvent,
    Progress,
    RecoveryEnd,
    decode_record,
    decode_state,
    encode_record,
)
from qpicar_ros.ros.node_runner import spin
from qpicar_ros.ros.ros_wiring import (
    CLOCK_TOPIC,
    ERROR,
    LATCHED,
    LIVELINESS_CHECK_PERIOD,
    LIVELINESS_LEASE,
    LOG_THROTTLE_SEC,
    OK,
    WARN,
    ClockWatch,
    Diagnostics,
    LivelinessWatch,
    declare_params,
    diagnostic_status,
    publishers_status,
)

LATENCY_SAMPLES = 1000
RECOVERY_CHECK_PERIOD = LIVELINESS_CHECK_PERIOD  # wall s between checks of the recovery node and of /clock
RATE_WARN_S = 5.0  # wall s the diagnostic stays WARN after a state was dropped for coming too soon


class AgentNode(Node):
    PARAMETERS = (AgentConfig, AgentNodeParams)

    def __init__(self, **kwargs):
        # A DQN's torch (1.5-2.5 s to import) loads in load_or_create, after the node exists: its DDS participant
        # discovers the graph meanwhile on its own threads (the first command, issue 23). The cmd_vel publisher
        # comes last: the sim graph's tick 0 waits for it (hold_for_commander), so the subscriptions are up too.
        super().__init__("agent", **kwargs)
        config = declare_params(self, AgentConfig)
        node = declare_params(self, AgentNodeParams)
        self.car = node.car
        path, self.autosave_every, overwrite = node.checkpoint, node.autosave_every, node.overwrite
        ranges_window, diagnostics_period = node.ranges_window, node.diagnostics_period

        self.checkpoint = checkpoint_file(path, default_checkpoint_name(config.algorithm))
        if config.learn and config.policy == "learner":
            refuse_unwritable(self.checkpoint)
        self.overwrite = overwrite
        self.lock = FileLock(self.checkpoint, "agent")  # one graph per checkpoint: FileInUseError refuses the start
        try:
            self.core, loaded = load_or_create(self.checkpoint, config, overwrite)  # CheckpointError: refuse to start
        except BaseException:
            self.lock.release()
            raise
        self.config = config
        self.bad_messages = 0
        self.crash_events = 0
        self.saves = 0
        self.save_failures = 0
        self.latencies = deque(maxlen=LATENCY_SAMPLES)  # s, state received -> Twist published
        # Which states get a command, and the command: qpicar_ros.core.tick (the stamp rules of msg_notes/topics.md).
        self.tick = AgentSide(self.core, self.car, self, self._now, ranges_window, node.recovery_timeout,
                              node.control_period or None)
        self.gate, self.lineup = self.tick.gate, self.tick.lineup
        self._destroyed = False
        # tensorboard_dir '': off, nothing imported; without the tensorboard extra: one warning, nothing logged.
        self.curves = EpisodeScalars(ScalarLogger(node.tensorboard_dir, warn=self.get_logger().warning), self.core)
        self.progress_pub = self.create_publisher(Float64MultiArray, PROGRESS_TOPIC, 10)
        self.diagnostics = Diagnostics(self)
        self.create_subscription(Int32MultiArray, STATE_TOPIC, self._on_state, 10)
        self.create_subscription(Bool, RECOVERY_ACTIVE_TOPIC, self._on_recovery_active, LATCHED)
        self.create_subscription(Float64MultiArray, RECOVERY_END_TOPIC, self._on_recovery_end, 10)
        self.create_subscription(Float64MultiArray, CRASH_TOPIC, self._on_crash, 10)
        # input=ranges, car: the state's own readings, from the Range topics, sonar/set or the state itself
        self.readings = None if self.lineup is None else AgentReadings(self, self.tick, node.readings_from_set,
                                                                        node.readings_from_state)
        self.commands = CommandPublisher(self, node.cmd_vel.use_stamped_cmd_vel)
        # Wall time, as every node's: on a lockstep sim's clock (25x the wall) 1 s would be 25 arrays a second.
        self.create_timer(diagnostics_period, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._watch_peers(node.clock_timeout)
        self._log_start(config, loaded)

    def _watch_peers(self, clock_timeout: float) -> None:
        """The recovery node's liveliness and, under use_sim_time, /clock, checked on a wall timer (issue 22)."""
        self.recovery_stops = 0
        self._silence_logged = 0  # gate.recoveries_lost already logged
        # The recovery process's liveliness: a kill -9 is heard within its lease, not after DDS's 20 s.
        self.recovery_liveliness = LivelinessWatch(self, Bool, RECOVERY_ACTIVE_TOPIC, LATCHED,
                                                   self._on_recovery_liveliness)
        # Under use_sim_time, /clock on the wall clock: a killed sim stops the ROS clock, and every ROS timer.
        self.clock_watch = ClockWatch(self, clock_timeout, self._on_clock)
        self.clock_stops = 0  # zero Twists sent while /clock was stopped
        self._rate_seen, self._rate_warn_until = 0, 0.0  # rate drops seen by the diagnostics, and WARN until
        self.create_timer(RECOVERY_CHECK_PERIOD, self._check_recovery, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _log_start(self, config: AgentConfig, loaded: bool) -> None:
        run = f"continuing run {self.core.run_id} at episode {self.core.episode}" if loaded else "new run"
        learner = config.algorithm if config.policy == "learner" else f"baseline {config.policy}"
        if config.algorithm == "dqn" and config.policy == "learner":
            learner += f" ({config.dqn_mode}, {config.activation}, input {config.input})"
        self.get_logger().info(f"{learner}, learn={config.learn}, checkpoint {self.checkpoint}: {run}")
        if not config.learn and not loaded and config.policy == "learner":
            self.get_logger().warning("learn=false without a checkpoint: evaluating an untrained policy")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- subscriptions -----------------------------------------------------------------------------------------

    def _on_state(self, msg: Int32MultiArray) -> None:
        received = time.perf_counter()
        try:
            record = decode_state(msg) if self.readings is None else self.readings.state(msg)
        except ValueError as err:
            self.bad(f"state: {err}")
            return
        if record is not None:
            self.tick.state(record, received)

    def _on_recovery_active(self, msg: Bool) -> None:
        self.tick.active(bool(msg.data))

    def _on_recovery_end(self, msg: Float64MultiArray) -> None:
        end = self._record(RecoveryEnd, msg, RECOVERY_END_TOPIC)
        if end is not None:
            self.tick.end(end)

    def _on_crash(self, msg: Float64MultiArray) -> None:
        if self._record(CrashEvent, msg, CRASH_TOPIC) is not None:
            self.crash_events += 1

    def _record(self, cls, msg: Float64MultiArray, topic: str):
        """The record `cls` in `msg`, or None for a bad message (counted and logged, never raised)."""
        try:
            return decode_record(cls, msg)
        except ValueError as err:
            self.bad_messages += 1
            self.get_logger().warning(f"{topic}: {err}", throttle_duration_sec=LOG_THROTTLE_SEC)
            return None

    def _on_recovery_liveliness(self, lost: bool) -> None:
        if not lost:
            self.gate.on_recovery_alive()
        # Mid-recovery at once (the car has no commander); else a lease later, from _check_recovery: on a loaded
        # machine a live node's assertion came late (lost for 0.04-0.15 s) and stopped a training graph.
        elif not (self.gate.recovering or time.monotonic() - self.recovery_liveliness.lost_since >= LIVELINESS_LEASE):
            return
        elif self.gate.on_recovery_gone(f"its process stopped running: no liveliness for "
                                        f"{LIVELINESS_LEASE:g} s", crashed=True, until_alive=True):
            self._check_recovery()  # the stop goes out now, not at the next check
            self._publish_diagnostics()

    def _on_clock(self, stopped: str) -> None:
        if stopped:
            self.get_logger().error(f"{stopped}: stopping the car until it ticks again")
            self._stop_for_clock()
        else:
            self.get_logger().info(f"{CLOCK_TOPIC} ticks again")
        self._publish_diagnostics()  # now, not at the next period: the ERROR within the control period

    def _stop_for_clock(self) -> None:
        self.clock_stops += 1
        self.commands.stop(self.get_clock().now().nanoseconds)

    def _check_recovery(self) -> None:
        """While recovering, the recovery node must still be there: else stop the car (it has no commander).
        Under use_sim_time, /clock must still tick: else stop the car too (ClockWatch)."""
        self.recovery_liveliness.poll()
        if self.recovery_liveliness.lost and not self.gate.recovery_silent:
            self._on_recovery_liveliness(True)
        if self.clock_watch.check():
            self._stop_for_clock()
        if not (self.gate.recovering or self.gate.recovery_silent):
            return
        if not self.gate.recovery_silent and self.count_publishers(RECOVERY_ACTIVE_TOPIC) == 0:
            self.gate.on_recovery_gone()
        if self.gate.recovery_silent:
            if self._silence_logged != self.gate.recoveries_lost:
                self._silence_logged = self.gate.recoveries_lost
                self.get_logger().error(f"recovery silent ({self.gate.silent_reason}): stopping the car until "
                                        "recovery/end (or a restarted recovery node)")
            self.recovery_stops += 1
            self.commands.stop(self.get_clock().now().nanoseconds)

    # --- the tick's outputs (qpicar_ros.core.tick.AgentSide's `out`) -----------------------------------------------

    @property
    def misaligned_states(self) -> int:
        return self.tick.misaligned_states

    def command(self, linear_x: float, angular_z: float, answers_ns: int, received: float) -> None:
        self.commands.publish(linear_x, angular_z, answers_ns)
        self.latencies.append(time.perf_counter() - received)

    def warn(self, text: str, throttle: bool) -> None:
        # Two call sites: rclpy raises (ValueError: the agent died mid-training) if one line logs throttled and not.
        if throttle:
            self.get_logger().warning(text, throttle_duration_sec=LOG_THROTTLE_SEC)
        else:
            self.get_logger().warning(text)

    def bad(self, reason: str) -> None:
        """Bad input never kills the node: count it, log it (throttled) and stop the car."""
        self.bad_messages += 1
        self.get_logger().warning(f"{reason} ({self.bad_messages} bad so far); stopping the car",
                                  throttle_duration_sec=LOG_THROTTLE_SEC)
        if not self.core.recovering:  # while recovering, recovery owns the tick's command
            self.commands.stop(self.get_clock().now().nanoseconds)

    # --- episodes, progress, checkpoints -----------------------------------------------------------------------

    def episode_ended(self) -> None:
        s = self.core.stats()
        self.progress_pub.publish(encode_record(Progress(s.episode, s.epsilon, s.duration, s.mean_duration, s.loss)))
        self.get_logger().info(
            f"episode {s.episode}: {s.duration:.2f} s crash-free (mean of last {self.core.stats_count}: "
            f"{s.mean_duration:.2f} s), epsilon {s.epsilon:.3f}, loss {s.loss:.4g}, {s.steps} steps"
        )
        self.curves.episode_ended()
        if self.core.learning and self.autosave_every and s.episode % self.autosave_every == 0:
            self.save()

    def save(self) -> bool:
        """Write the checkpoint; a failure is logged and counted, never raised (the car keeps driving)."""
        try:
            self.core.save(self.checkpoint, overwrite=self.overwrite)
        except (CheckpointError, OSError) as err:
            self.save_failures += 1
            self.get_logger().error(f"checkpoint not saved: {err}")
            return False
        self.overwrite = False  # the file is this run's now
        self.saves += 1
        return True

    def latency_ms(self) -> tuple[float, float]:
        if not self.latencies:
            return math.nan, math.nan
        median, p99 = np.percentile(np.asarray(self.latencies) * 1e3, [50, 99])
        return float(median), float(p99)

    def _publish_diagnostics(self) -> None:
        self.diagnostics.publish(self.diagnostic_statuses())

    def diagnostic_statuses(self) -> list:
        s = self.core.stats()
        median, p99 = self.latency_ms()
        rate_dropped = self.tick.rate.dropped if self.tick.rate is not None else 0
        if rate_dropped != self._rate_seen:
            self._rate_seen, self._rate_warn_until = rate_dropped, time.monotonic() + RATE_WARN_S
        too_fast = time.monotonic() < self._rate_warn_until
        ok = self.save_failures == 0 and self.bad_messages == 0 and not too_fast
        stopped = self.gate.recovery_silent or self.clock_watch.stopped
        level = ERROR if stopped else (OK if ok else WARN)
        message = "recovering" if self.core.recovering else ("learning" if self.config.learn else "evaluating")
        if too_fast:
            message += (f"; states faster than the control period ({self.tick.rate.period_ns * 1e-9:g} s) dropped: "
                        f"{rate_dropped} so far")
        if self.gate.recovery_silent:
            message = f"recovery silent ({self.gate.silent_reason}): car stopped"
        if self.clock_watch.stopped:
            message = f"{self.clock_watch.stopped}: car stopped"
        return [diagnostic_status(
            f"{self.get_name()}: learning", level, message, {
                "algorithm": self.config.algorithm, "episode": s.episode, "epsilon": round(s.epsilon, 4),
                "steps": s.steps, "last_duration_s": s.duration, "mean_duration_s": s.mean_duration,
                "loss": s.loss, "latency_median_ms": round(median, 3), "latency_p99_ms": round(p99, 3),
                "bad_messages": self.bad_messages, "dropped_states": self.core.dropped_states,
                "misaligned_states": self.misaligned_states,
                "states_without_readings": self.readings.states_without_readings if self.readings else 0,
                "states_answered_by_recovery": self.gate.states_answered_by_recovery,
                "recovery_fallbacks": self.gate.fallbacks, "recoveries_lost": self.gate.recoveries_lost,
                "recovery_stops": self.recovery_stops, "recovery_liveliness_losses": self.recovery_liveliness.losses,
                "rate_dropped": rate_dropped, "clock_stops": self.clock_stops,
                "truncated_episodes": self.core.truncated_episodes, "crash_events": self.crash_events,
                "checkpoint": self.checkpoint, "saves": self.saves, "save_failures": self.save_failures,
            }), publishers_status(self, [STATE_TOPIC, RECOVERY_ACTIVE_TOPIC, RECOVERY_END_TOPIC])]

    def destroy_node(self):
        # Ctrl-C and SIGTERM end here (node_runner.spin): keep what was learned.
        if not self._destroyed:
            self._destroyed = True
            if self.core.learning and self.core.steps:
                self.save()
            self.curves.close()
            self.lock.release()
        super().destroy_node()


def main(args=None):
    spin(AgentNode, args)
