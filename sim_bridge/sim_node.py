"""The simulator node: the World of sim_bridge.world in the ROS graph (`ros2 run qpicar_ros sim`).

Publishes /clock, the six sonar Ranges (each stamped with its capture time), sonar/set (the tick's stamp and
the six capture stamps), sim/odom and sim/contact once per control period; drives the car from cmd_vel. Modes:
  realtime  (default) a wall-clock timer steps the world every control_period / real_time_factor
  lockstep  every cmd_vel advances exactly one control period, published straight from the callback;
            without a command for lockstep_timeout wall seconds the world advances with a zero command (the
            commander is silent: a dead agent must not keep the car driving) and /diagnostics says so.
            With use_stamped_cmd_vel, only the first TwistStamped stamped with the current tick's time
            advances it (qpicar_ros/ros/cmd_vel.py): a late or second command for a tick is dropped and counted.
The node is the clock source: it never uses sim time itself, and stamps everything with the world's time.
"""
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.wait_for_message import wait_for_message
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from qpicar_ros.core.file_lock import FileInUseError, FileLock
from qpicar_ros.core.layout import CMD_VEL_TOPIC, CONTACT_TOPIC, ODOM_TOPIC, SONAR_SET_TOPIC, SONARS
from qpicar_ros.core.sonar_input import capture_stamps
from qpicar_ros.ros.messages import SonarSetEncoder, stamp_ns
from qpicar_ros.ros.node_runner import quiet_at_shutdown, spin
from qpicar_ros.ros.ros_env import other_hosts_reachable
from qpicar_ros.ros.ros_wiring import (
    CLOCK_QOS,
    CLOCK_TOPIC,
    ERROR,
    OK,
    WARN,
    Diagnostics,
    declare_params,
    diagnostic_status,
    publishers_status,
    with_lease,
)
from sim_bridge.sim_params import SimParams
from sim_bridge.tick_zero_hold import TickZeroHold
from sim_bridge.visualisation import SimVisualisation
from sim_bridge.world import StepResult, World, WorldConfig

SENSOR_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# /clock: ros_wiring.CLOCK_QOS, keep last 10, not 1: a reader a few ticks behind (a recorder on a busy machine)
# still gets every tick's /clock (with 1, scripts/bench_graph_record.py found ticks missing from recordings); the
# sim's clients read the latest. Offered with a liveliness lease: the nodes on its clock hear at once that the
# sim is gone (liveliness.ClockWatch).
ODOM_FRAME, BASE_FRAME = "odom", "base_link"
# Wall s a starting sim process listens for another host's /clock before it makes its own (check_start). Above
# the longest pause of a live sim's /clock (a lockstep sim waiting for a silent commander ticks every
# lockstep_timeout, 0.5 s) plus discovery on localhost when it is quick (0.01-0.3 s measured).
SECOND_GRAPH_WINDOW = 1.0


def domain_lock_path(domain: str) -> Path:
    """The file a sim process holds (flock) while it runs in ROS domain `domain` on this machine."""
    return Path(tempfile.gettempdir()) / "qpicar_ros_sims" / f"domain_{domain}"


class SecondGraphError(ValueError):
    """Another graph's sim runs in this ROS domain: this one refuses to start (node_runner's one line)."""


class SimNode(Node):
    PARAMETERS = (SimParams,)
    domain_lock: FileLock | None = None  # held by a sim process for its life (check_start)

    @staticmethod
    def check_start() -> None:
        """The graph started second in a ROS domain refuses (issue 22); node_runner calls this before the node is
        made, so a refused sim never publishes. On this machine "second" is known from a lock, not from DDS
        discovery (which took up to 2.2 s here, so a listening window missed half the second graphs): the sim
        process holds `domain_lock_path(ROS_DOMAIN_ID)` while it runs, and the kernel releases it when the
        process dies, even by kill -9, so a restart is never blocked. A graph on another host is only heard: a
        /clock that ticks within SECOND_GRAPH_WINDOW while this sim has published none; the sim listens only
        where DDS can reach another host (ros_env.other_hosts_reachable: not with the discovery range LOCALHOST,
        as every script here sets it), so a local start does not wait for it. The first graph keeps running.
        In-process nodes (tests) skip the check."""
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        advice = (f"start this graph with its own ROS_DOMAIN_ID (a namespace does not separate {CLOCK_TOPIC}), or "
                  f"stop the other one")
        try:
            SimNode.domain_lock = FileLock(domain_lock_path(domain), "sim")
        except FileInUseError as err:
            raise SecondGraphError(f"another graph's sim runs in ROS_DOMAIN_ID {domain} on this machine "
                                   f"({err.holder}): {advice}") from None
        if not other_hosts_reachable():
            return
        probe = rclpy.create_node("sim_start_check", use_global_arguments=False, start_parameter_services=False,
                                  enable_rosout=False)
        try:
            heard, clock = wait_for_message(ClockMsg, probe, CLOCK_TOPIC, qos_profile=CLOCK_QOS,
                                            time_to_wait=SECOND_GRAPH_WINDOW)
        finally:
            probe.destroy_node()
        if heard:
            t = clock.clock.sec + clock.clock.nanosec * 1e-9
            raise SecondGraphError(f"another graph's {CLOCK_TOPIC} ticks in ROS_DOMAIN_ID {domain} (at {t:.2f} s): "
                                   f"{advice}")

    def __init__(self, **kwargs):
        super().__init__("sim", **kwargs)
        if self.get_parameter("use_sim_time").value:
            # The sim is the clock source: waiting on its own /clock would stall it.
            self.get_logger().warning("use_sim_time is ignored by the sim node: it publishes /clock")
            self.set_parameters([Parameter("use_sim_time", value=False)])
        config = declare_params(self, SimParams)
        self.mode, self.real_time_factor = config.mode, config.real_time_factor
        self.lockstep_timeout, self.cmd_timeout = config.lockstep_timeout, config.cmd_timeout
        stamped, seed = config.cmd_vel.use_stamped_cmd_vel, config.seed
        self.world = World(config.world, seed=seed)
        self.car = self.world.car
        self._create_outputs(config.markers_max_rate)
        self.create_service(Trigger, "sim/reset", self._on_reset)
        if stamped:
            self.create_subscription(TwistStamped, CMD_VEL_TOPIC, self._on_stamped_cmd, SENSOR_QOS)
        else:
            self.create_subscription(Twist, CMD_VEL_TOPIC, self._on_cmd, SENSOR_QOS)

        self.command = (0.0, 0.0)
        self.command_time = 0.0  # world time of the last cmd_vel
        self.bad_commands = 0
        self.stale_commands = 0  # lockstep, stamped: commands not stamped with the current tick
        self.timeout_ticks = 0  # lockstep: ticks advanced by the timeout, with a zero command
        self.silent_ticks = 0  # lockstep: timeout ticks since the last cmd_vel (the commander's silence)
        self.timeout_stops = 0  # realtime: ticks stopped by cmd_timeout
        self.tick_ns = 0  # stamp of the last published tick
        self.ticks = 0
        # A steady wall clock: independent of use_sim_time and of anything on /clock.
        wall = self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.command_wall_ns = wall.now().nanoseconds  # wall time of the last cmd_vel (or of the start)
        if self.mode == "lockstep":
            self.timer = self.create_timer(self.lockstep_timeout, self._on_lockstep_timeout, clock=wall)
        else:
            period = self.world.config.control_period / self.real_time_factor
            self.timer = self.create_timer(period, self._on_realtime_tick, clock=wall)
        self.diagnostics = Diagnostics(self)
        self.create_timer(1.0, self._publish_diagnostics, clock=wall)
        # tick 0: the first sonar set, at the start pose; last_result: what /diagnostics reports, held tick 0 too
        first = self.last_result = self.world.reset()
        self._held = None  # hold_for_recorder, hold_for_commander: tick 0 kept back (TickZeroHold)
        if self.mode == "lockstep" and (config.hold_for_recorder or config.hold_for_commander):
            self._held = TickZeroHold(self, first, config.hold_for_recorder, config.hold_for_commander,
                                      config.hold_timeout, self._release_tick_0, config.hold_for_readers)
        else:
            self.publish(first)
        self.get_logger().info(
            f"sim: {self.mode} mode, control period {self.world.config.control_period} s, seed {seed}, "
            f"arena {self.world.config.arena_diameter} m"
        )

    def _create_outputs(self, markers_max_rate: float) -> None:
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", with_lease(CLOCK_QOS))
        self.range_pubs = [self.create_publisher(Range, s.topic, SENSOR_QOS) for s in SONARS]
        self.set_pub = self.create_publisher(Float64MultiArray, SONAR_SET_TOPIC, SENSOR_QOS)
        self._set_encoder = SonarSetEncoder(readings=True)  # the readings too: readings_from_set
        self.odom_pub = self.create_publisher(Odometry, ODOM_TOPIC, SENSOR_QOS)
        self.contact_pub = self.create_publisher(Bool, CONTACT_TOPIC, SENSOR_QOS)
        self.visualisation = SimVisualisation(self, self.world.config, markers_max_rate)  # sim/markers, /tf
        self._ranges = [self._range_template(s, self.world.config) for s in SONARS]
        # float32, as a Range delivers them (its fields are float32): the set's readings are the Ranges' values.
        self._range_limits = tuple(float(np.float32(v)) for v in (self._ranges[0].min_range, self._ranges[0].max_range))
        # Built once and refilled every tick: Odometry alone is a dozen nested messages to construct.
        self._clock_msg = ClockMsg()  # not _clock: rclpy.Node's own clock
        self._odom = Odometry()
        self._odom.header.frame_id, self._odom.child_frame_id = ODOM_FRAME, BASE_FRAME

    @staticmethod
    def _range_template(sonar, cfg: WorldConfig) -> Range:
        msg = Range()
        msg.header.frame_id = sonar.frame_id
        msg.radiation_type = Range.ULTRASOUND
        msg.field_of_view = 2.0 * cfg.sonar_half_angle
        msg.min_range, msg.max_range = cfg.sonar_min_range, cfg.sonar_max_range
        return msg

    # -- inputs ------------------------------------------------------------------------------------------------
    def _on_stamped_cmd(self, msg: TwistStamped) -> None:
        if self.mode == "lockstep" and stamp_ns(msg) != self.tick_ns:
            self.stale_commands += 1
            self.get_logger().debug(f"cmd_vel stamped {stamp_ns(msg)} ns answers no current tick ({self.tick_ns} ns): "
                                    "dropped")
            return
        self._on_cmd(msg.twist)

    def _on_cmd(self, msg: Twist) -> None:
        linear_x, angular_z = msg.linear.x, msg.angular.z
        if not (math.isfinite(linear_x) and math.isfinite(angular_z)):
            self.bad_commands += 1
            self.get_logger().warning(f"non-finite cmd_vel ({linear_x}, {angular_z}): stopping the car "
                                      f"({self.bad_commands} so far)", throttle_duration_sec=5.0)
            linear_x, angular_z = 0.0, 0.0
        self.command = (linear_x, angular_z)
        self.command_time = self.world.time
        self.command_wall_ns = self.wall.now().nanoseconds
        self.silent_ticks = 0
        if self.mode == "lockstep" and self._held is None:  # while tick 0 is held no command answers a tick
            self.timer.reset()
            self.publish(self.world.step(*self.command))

    def _release_tick_0(self, first: StepResult) -> None:
        self._held = None
        self.command_wall_ns = self.wall.now().nanoseconds  # the commander's silence counts from tick 0
        self.timer.reset()
        self.publish(first)

    def _on_lockstep_timeout(self) -> None:
        if self._held is not None:  # the hold publishes tick 0
            return
        # Nobody answered the tick: the commander is silent (dead, or slower than the timeout). The car holds
        # still, as the headless loop's tick without a command does (a stop), instead of driving on blind.
        self.timeout_ticks += 1
        self.silent_ticks += 1
        self.command = (0.0, 0.0)
        self.publish(self.world.step(*self.command))

    def silence_s(self) -> float:
        """Wall seconds since the last cmd_vel (or since the start)."""
        return (self.wall.now().nanoseconds - self.command_wall_ns) * 1e-9

    def commander_status(self):
        """The sim's view of whoever commands the car: silent when the car moved on a timeout, not a command."""
        silence = self.silence_s()
        if self._held is not None:
            return OK, f"lockstep: tick 0 held until there is {', '.join(self._held.missing()) or 'nothing missing'}"
        if self.mode == "lockstep" and self.silent_ticks >= 2:  # one late answer is not silence
            return ERROR, (f"silent commander: no cmd_vel for {self.silent_ticks} ticks ({silence:.1f} s), "
                           "advancing with a zero command")
        if self.mode == "realtime" and self.cmd_timeout > 0.0 and self.command == (0.0, 0.0) \
                and self.world.time - self.command_time > self.cmd_timeout:
            return ERROR, (f"silent commander: no cmd_vel for {self.world.time - self.command_time:.1f} s "
                           f"(sim time, > cmd_timeout {self.cmd_timeout} s), car stopped")
        if self.bad_commands:
            return WARN, f"{self.bad_commands} non-finite cmd_vel refused"
        return OK, f"{self.mode}, t={self.world.time:.2f} s"

    @quiet_at_shutdown  # a tick or a report that races Ctrl-C: the stop goes on
    def _publish_diagnostics(self) -> None:
        # Commands that came late or twice (stale_commands) and ticks nobody commanded in time (timeout_ticks)
        # are what slows a lockstep graph down or would break it: visible here, not only in a debug log.
        level, message = self.commander_status()
        self.diagnostics.publish([diagnostic_status(
            f"{self.get_name()}: world", level, message, {
                "sim_time_s": round(self.world.time, 3), "ticks": self.ticks, "timeout_ticks": self.timeout_ticks,
                "silent_ticks": self.silent_ticks, "silence_s": round(self.silence_s(), 3),
                "timeout_stops": self.timeout_stops, "stale_commands": self.stale_commands,
                "bad_commands": self.bad_commands, "contact": self.last_result.contact}),
            # Two sims (two graphs in one ROS domain): /clock jumps and commands cross; named, not guessed at.
            publishers_status(self, ["/clock", *(s.topic for s in SONARS), SONAR_SET_TOPIC])])

    def _on_realtime_tick(self) -> None:
        if self.cmd_timeout > 0.0 and self.world.time - self.command_time > self.cmd_timeout:
            self.command = (0.0, 0.0)  # like the hardware driver: no fresh command, no motion
            self.timeout_stops += 1
        self.publish(self.world.step(*self.command))

    def _on_reset(self, request, response):
        result = self.world.reset()
        response.success = True
        response.message = f"car at x={result.pose[0]:.3f} y={result.pose[1]:.3f} yaw={result.pose[2]:.3f}"
        return response

    # -- outputs -----------------------------------------------------------------------------------------------
    @quiet_at_shutdown  # a tick or a report that races Ctrl-C: the stop goes on
    def publish(self, result: StepResult) -> None:
        """One tick: /clock first, then the six sonars, each stamped with its capture time, the tick's sonar/set,
        odometry and contact (stamped with the world time)."""
        self.ticks += 1
        self.last_result = result
        self.tick_ns = ns = round(result.time * 1e9)
        clock = self._clock_msg
        clock.clock.sec, clock.clock.nanosec = divmod(ns, 1_000_000_000)
        self.clock_pub.publish(clock)
        # The tick's identity is its stamp (state, cmd_vel); each reading carries the time it was captured
        # (the board's round robin, msg_notes/topics.md "Capture times"), in ns as the headless loop takes it.
        captures = capture_stamps(result.capture_times)
        readings = {}
        for sonar, msg, pub in zip(SONARS, self._ranges, self.range_pubs, strict=True):
            # The set carries each reading as its Range does (float32), so both paths see the same value. A Range
            # nobody subscribes is not sent: the sim graph's nodes read sonar/set (readings_from_set), and a
            # recorder, RViz or `ros2 topic echo` subscribing gets every tick's from then on.
            readings[sonar.name] = value = float(np.float32(result.readings[sonar.name]))
            if pub.get_subscription_count():
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(captures[sonar.name], 1_000_000_000)
                msg.range = value
                pub.publish(msg)
        self.set_pub.publish(self._set_encoder.encode(ns, captures, readings, self._range_limits))
        # Debug topics cost a message each per tick: only build them for a listener.
        if self.odom_pub.get_subscription_count():
            self.odom_pub.publish(self._odometry(self._odom, result, clock.clock))
        if self.contact_pub.get_subscription_count():
            self.contact_pub.publish(Bool(data=result.contact))
        self.visualisation.publish(result, clock.clock)  # only for a listener, too

    @staticmethod
    def _odometry(odom: Odometry, result: StepResult, stamp) -> Odometry:
        """`odom` (frames set) filled with the tick's pose and twist."""
        odom.header.stamp = stamp
        x, y, yaw = result.pose
        odom.pose.pose.position.x, odom.pose.pose.position.y = x, y
        odom.pose.pose.orientation.z, odom.pose.pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = result.twist
        return odom


def main(args=None):
    spin(SimNode, args)


if __name__ == "__main__":
    main()
