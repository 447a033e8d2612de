"""The discretiser node: six sonars in, the report's learning state out on `state` (msg_notes/discretiser.md).

Thin wiring of the discretiser's part of the tick (qpicar_ros.core.tick.StateSide):
SonarInput validates (REP 117), counts and watches for stale sensors;
qpicar_ros.core.discretise's levels/is_crash make the state. While any
sonar is stale the node publishes no state and a zero Twist every
`stale_check_period`, so the car never drives blind. While a sonar topic has
more than one publisher (two graphs in one ROS domain) it does the same.
"""
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Int32MultiArray

from qpicar_ros.core import params
from qpicar_ros.core.discretise import Thresholds
from qpicar_ros.core.layout import SONAR_BY_NAME, SONAR_NAMES, SONAR_SET_TOPIC, STATE_TOPIC
from qpicar_ros.core.node_params import DiscretiserParams
from qpicar_ros.core.tick import StateSide
from qpicar_ros.ros import ros_wiring
from qpicar_ros.ros.cmd_vel import CommandPublisher
from qpicar_ros.ros.messages import encode_state
from qpicar_ros.ros.node_runner import spin
from qpicar_ros.ros.ros_wiring import (
    LIVELINESS_CHECK_PERIOD,
    LOG_THROTTLE_SEC,
    ClockWatch,
    Diagnostics,
    SonarFeed,
    declare_params,
    diagnostic_status,
    sonar_statuses,
)

# Thresholds change at run time (the crash rule of a running car); every other parameter is read-only.
THRESHOLD_PARAMETERS = tuple(spec.name for spec in params.specs(Thresholds))
# Wall s between checks for a second publisher of a sonar topic: on the steady clock, since the readings of
# two sims mixed on one topic can stall the ROS clock too; well inside one control period (0.25 s).
CROSSTALK_CHECK_PERIOD = 0.2
SONAR_TOPICS = (*(SONAR_BY_NAME[name].topic for name in SONAR_NAMES), SONAR_SET_TOPIC)


class DiscretiserNode(Node):
    PARAMETERS = (DiscretiserParams,)

    def __init__(self, **kwargs):
        super().__init__("discretiser", **kwargs)
        config = declare_params(self, DiscretiserParams, writable=THRESHOLD_PARAMETERS)
        stale_timeout = config.stale_timeout
        self.add_on_set_parameters_callback(self._check_thresholds)
        self.add_post_set_parameters_callback(self._apply_thresholds)

        # The discretiser's part of the tick (qpicar_ros.core.tick): fresh sets of the state sonars -> states.
        self.tick = StateSide(config.thresholds, stale_timeout, **params.values(config.sonar_trust))
        self.input = self.tick.input
        self.states_published = 0
        self.stale_stops = 0
        self.state_pub = self.create_publisher(Int32MultiArray, STATE_TOPIC, 10)
        self.commands = CommandPublisher(self, config.cmd_vel.use_stamped_cmd_vel)
        self.diagnostics = Diagnostics(self)
        self.sonars = SonarFeed(self, self.input, SONAR_NAMES, self._now, self._publish_fresh_state,
                                config.readings_from_set)
        # The set's readings in each state (an input=car agent then reads the state alone): only the sim's sets
        # carry readings, so only with readings_from_set.
        self.readings_in_state = config.readings_in_state and config.readings_from_set
        if config.readings_in_state and not config.readings_from_set:
            self.get_logger().warning("readings_in_state needs readings_from_set (the sim's sets carry the "
                                      "readings): states without readings")
        self.create_timer(config.stale_check_period, self._check_stale)
        # Wall time, as every node's: on a lockstep sim's clock (25x the wall) 1 s would be 25 arrays a second.
        self.create_timer(config.diagnostics_period, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.crosstalk = ""  # sonar topics with more than one publisher: no states, the car stopped
        self.crosstalk_stops = 0
        self.create_timer(CROSSTALK_CHECK_PERIOD, self._check_crosstalk, clock=Clock(clock_type=ClockType.STEADY_TIME))
        # Under use_sim_time the stale check runs on the ROS clock, which stops with /clock (a killed sim): this
        # watch runs on the wall clock and stops the car instead (liveliness.ClockWatch).
        self.clock_watch = ClockWatch(self, config.clock_timeout, self._on_clock)
        self.clock_stops = 0
        if self.clock_watch.enabled:
            self.create_timer(LIVELINESS_CHECK_PERIOD, self._check_clock, clock=Clock(clock_type=ClockType.STEADY_TIME))
        th = self.thresholds
        self.get_logger().info(f"levels at {th.crash}/{th.near}/{th.far} m, corner margin {th.corner_margin} m, "
                               f"stale after {stale_timeout} s")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _publish_fresh_state(self, now: float) -> None:
        state = self.tick.take(now)
        if state is None or self.crosstalk:  # readings of two graphs mixed: no state from them
            return
        record = state[0]
        sonar_set = self.sonars.last_set if self.readings_in_state else None
        # The state's stamp is the tick of the set it was taken from (take_fresh), the last one fed.
        self.state_pub.publish(encode_state(record, sonar_set if sonar_set is not None
                                            and sonar_set.tick_ns == record.stamp_ns else None))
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

    def _on_clock(self, stopped: str) -> None:
        if stopped:
            self.get_logger().error(f"{stopped}: no state, stopping the car until it ticks again")
            self._stop_for_clock()
        else:
            self.get_logger().info("/clock ticks again")
        self._publish_diagnostics()  # now, not at the next period: the ERROR within the control period

    def _check_clock(self) -> None:
        if self.clock_watch.check():
            self._stop_for_clock()

    def _stop_for_clock(self) -> None:
        self.commands.stop(self.get_clock().now().nanoseconds)
        self.clock_stops += 1

    def _check_crosstalk(self) -> None:
        """Two publishers on a sonar topic (two graphs in one ROS domain): no states, and the car stopped."""
        self.crosstalk = ", ".join(ros_wiring.extra_publishers(
            {topic: self.count_publishers(topic) for topic in SONAR_TOPICS}))
        if self.crosstalk:
            self.commands.stop(self.get_clock().now().nanoseconds)
            self.crosstalk_stops += 1
            self.get_logger().error(f"more than one publisher on {self.crosstalk}: no state, stopping the car",
                                    throttle_duration_sec=LOG_THROTTLE_SEC)

    def _publish_diagnostics(self) -> None:
        now = self._now()
        stale = self.input.stale(now)
        statuses = sonar_statuses(self, self.input, now)
        clock = self.clock_watch.stopped
        statuses.append(diagnostic_status(
            f"{self.get_name()}: state", ros_wiring.ERROR if stale or self.crosstalk or clock else ros_wiring.OK,
            f"{clock}: stopping the car" if clock else "stale sonars: stopping the car" if stale else
            f"two publishers on {self.crosstalk}: stopping the car" if self.crosstalk else "publishing states",
            {"states_published": self.states_published, "stale_stops": self.stale_stops,
             "crosstalk_stops": self.crosstalk_stops, "clock_stops": self.clock_stops}))
        statuses.append(self.sonars.status())
        statuses.append(ros_wiring.publishers_status(self, SONAR_TOPICS))
        self.diagnostics.publish(statuses)

    @property
    def thresholds(self) -> Thresholds:
        return self.tick.thresholds

    def _check_thresholds(self, changes) -> SetParametersResult:
        try:
            self._thresholds_with(changes)
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply_thresholds(self, changes) -> None:
        self.tick.thresholds = self._thresholds_with(changes)

    def _thresholds_with(self, changes) -> Thresholds:
        """The thresholds with the changed parameters applied; ValueError when they are invalid."""
        values = params.values(self.thresholds)
        values.update({p.name: p.value for p in changes if p.name in THRESHOLD_PARAMETERS})
        return params.build(Thresholds, values)


def main(args=None):
    spin(DiscretiserNode, args)
