"""Closed loop in one executor: the lockstep sim, the discretiser, recovery and a drive-straight driver."""
import math

import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, Float64MultiArray, Int32MultiArray

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.crashlog import read_crash_log
from qpicar_ros.core.layout import (
    ACTION_FORWARD,
    CMD_VEL_TOPIC,
    CRASH_TOPIC,
    ODOM_TOPIC,
    RECOVERY_ACTIVE_TOPIC,
    STATE_TOPIC,
)
from qpicar_ros.nodes.discretiser_node import DiscretiserNode
from qpicar_ros.nodes.recovery_node import RecoveryNode
from qpicar_ros.ros.messages import CrashEvent, decode_record, decode_state
from qpicar_ros.ros.ros_wiring import LATCHED
from sim_bridge.sim_node import SimNode

SIM_TIME = [Parameter("use_sim_time", value=True)]


class StraightDriver(Node):
    """The agent's place in the tick protocol: one forward command per non-crash state while not recovering."""

    def __init__(self, context):
        super().__init__("driver", context=context)
        self.recovering = False
        self.states, self.crashes, self.active, self.odom = [], [], [], {}
        self.cmd_pub = self.create_publisher(Twist, CMD_VEL_TOPIC, 10)
        self.create_subscription(Int32MultiArray, STATE_TOPIC, self._on_state, 10)
        self.create_subscription(Bool, RECOVERY_ACTIVE_TOPIC, self._on_active, LATCHED)
        self.create_subscription(Float64MultiArray, CRASH_TOPIC,
                                 lambda m: self.crashes.append(decode_record(CrashEvent, m)), 10)
        self.create_subscription(Odometry, ODOM_TOPIC, self._on_odom, 10)
        self.forward = CarModel().action_twist(ACTION_FORWARD)

    def _on_active(self, msg: Bool) -> None:
        self.recovering = msg.data
        self.active.append(msg.data)

    def _on_state(self, msg) -> None:
        record = decode_state(msg)
        self.states.append(record)
        if record.crash or self.recovering:
            return
        twist = Twist()
        twist.linear.x, twist.angular.z = self.forward
        self.cmd_pub.publish(twist)

    def _on_odom(self, msg: Odometry) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.odom[round(t, 3)] = (msg.pose.pose.position.x, msg.pose.pose.position.y, msg.twist.twist.linear.x)


def test_driving_straight_into_the_wall_crashes_backs_off_and_logs_the_row(ros_context, executor, spin_until,
                                                                          tmp_path):
    log = tmp_path / "crash_log.csv"
    driver = StraightDriver(ros_context)
    discretiser = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    recovery = RecoveryNode(context=ros_context,
                            parameter_overrides=SIM_TIME + [Parameter("crash_log", value=str(log))])
    # The sim last: its first sonar set goes out when it starts; a short timeout re-sends until all are up.
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("seed", value=3), Parameter("lockstep_timeout", value=0.1)])
    for node in (driver, discretiser, recovery, sim):
        executor.add_node(node)

    assert spin_until(lambda: driver.crashes, timeout=30.0), "the car never crashed"
    assert spin_until(lambda: driver.active[-1:] == [False] and True in driver.active, timeout=30.0)
    crash = driver.crashes[0]
    recovery_end = recovery.controller.episode_start

    # Detected by the report's rule on the simulated sonars, on sim time.
    assert crash.episode == 1
    assert any(s.crash for s in driver.states)
    period = sim.world.config.control_period
    assert crash.crash_time == pytest.approx(round(crash.crash_time / period) * period, abs=1e-6)  # a sim tick
    # Backed off: the sim moved the car in reverse, away from the wall.
    reversing = [v for t, (_, _, v) in driver.odom.items() if crash.crash_time < t <= recovery_end + 1e-6]
    assert any(v < 0.0 for v in reversing)
    at_crash, after = driver.odom[round(crash.crash_time, 3)], driver.odom[round(recovery_end, 3)]
    assert math.hypot(after[0], after[1]) < math.hypot(at_crash[0], at_crash[1]) - 0.1
    assert recovery.controller.steps_reversed == 3
    # The discretiser never added a command: data stayed fresh.
    assert discretiser.stale_stops == 0

    rows = read_crash_log(log)
    assert rows[0].episode == 1
    assert rows[0].end_time == pytest.approx(crash.crash_time, abs=1e-3)
    assert rows[0].duration == pytest.approx(crash.duration, abs=1e-3)
