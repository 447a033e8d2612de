"""The recovery node with real Range publishers on a sim clock, in one executor."""
import pytest
from rclpy.parameter import Parameter
from sonar_rig import CLEAR, SIM_TIME, SonarRig, handled, published

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.crashlog import read_crash_log
from qpicar_ros.core.layout import CMD_VEL_TOPIC, CRASH_TOPIC, RECOVERY_ACTIVE_TOPIC, RECOVERY_SENSORS, SONAR_BY_NAME
from qpicar_ros.nodes.recovery_node import RecoveryNode
from qpicar_ros.ros.messages import CrashEvent, RecoveryEnd, decode_record

PERIOD = 0.1
CRASHED = {**CLEAR, "front": 0.10}


def start(ros_context, executor, spin_until, log_path, **params):
    overrides = SIM_TIME + [Parameter("crash_log", value=str(log_path))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    node = RecoveryNode(context=ros_context, parameter_overrides=overrides)
    rig = SonarRig(ros_context)
    executor.add_node(node)
    executor.add_node(rig)
    assert spin_until(lambda: rig.connected(CMD_VEL_TOPIC, CRASH_TOPIC, RECOVERY_ACTIVE_TOPIC, sonars=RECOVERY_SENSORS)
                      and rig.active)
    rig.tick_handled = handled(node, "/clock", *(SONAR_BY_NAME[n].topic for n in RECOVERY_SENSORS))
    rig.node_cmds = published(node, CMD_VEL_TOPIC)
    return node, rig


def drive(rig, spin_until, t, ticks, ranges, expect_command):
    """`ticks` sim ticks from `t`; while recovering the node answers each one with exactly one command."""
    for _ in range(ticks):
        before, handled_before, published_before = len(rig.cmds), rig.tick_handled.count, rig.node_cmds.count
        rig.publish_clock(t)
        rig.publish_ranges(t, ranges)
        if expect_command:
            assert spin_until(lambda n=before: len(rig.cmds) > n), f"no command at t={t:.1f}"
        else:
            assert spin_until(lambda n=handled_before: rig.tick_handled.count == n + 1 + len(RECOVERY_SENSORS)), (
                f"tick t={t:.1f} not handled")
            assert rig.node_cmds.count == published_before, f"a command at t={t:.1f}"
        t += PERIOD
    return t


def recover(node, rig, spin_until, t, ranges=CRASHED):
    """Tick from `t` until the node's recovery ends and the rig has heard recovery/active=false; time after."""
    for _ in range(100):
        t = drive(rig, spin_until, t, 1, ranges, expect_command=True)
        if rig.crashes and not node.controller.active:
            assert spin_until(lambda: rig.active[-1] is False)
            return t
    raise AssertionError("recovery did not end")


def test_crash_gives_one_event_active_true_then_false_three_reverse_steps_and_one_log_row(
        ros_context, executor, spin_until, tmp_path):
    log = tmp_path / "crash_log.csv"
    node, rig = start(ros_context, executor, spin_until, log)
    assert rig.active == [False]  # latched initial state
    t = drive(rig, spin_until, 5.0, 20, CLEAR, expect_command=False)
    assert rig.cmds == []  # not recovering: the agent's turn
    t_after = recover(node, rig, spin_until, t)

    assert len(rig.crashes) == 1
    event = decode_record(CrashEvent, rig.crashes[0])
    assert event.episode == 1
    assert event.crash_time == pytest.approx(7.0)
    assert event.duration == pytest.approx(2.0)  # the first tick (5.0 s) started episode 1
    assert rig.active == [False, True, False]
    # The stamped end names the sonar set recovery commanded last: the agent answers only later states.
    assert spin_until(lambda: rig.ends)
    end = decode_record(RecoveryEnd, rig.ends[0])
    assert end.episode == 2 and end.stamp_ns == round((t_after - PERIOD) * 1e9)

    car = CarModel()
    reverse = [c for c in rig.cmds if c.linear.x < 0.0]
    ticks_per_step = round(node.controller.config.step_duration / PERIOD)
    assert len(reverse) == 3 * ticks_per_step
    assert all(c.linear.x == pytest.approx(-car.reverse_speed) for c in reverse)
    steerings = [car.steering_from_twist(c.linear.x, c.angular.z) for c in reverse[::ticks_per_step]]
    assert steerings == pytest.approx(list(node.controller.steerings))
    assert rig.cmds[0].linear.x == 0.0 and rig.cmds[-1].linear.x == 0.0  # stop first, stop last

    rows = read_crash_log(log)
    assert len(rows) == 1
    assert (rows[0].episode, rows[0].start_time, rows[0].end_time) == (1, 5.0, 7.0)


def test_rear_blocked_means_no_reverse(ros_context, executor, spin_until, tmp_path):
    node, rig = start(ros_context, executor, spin_until, tmp_path / "log.csv")
    recover(node, rig, spin_until, 1.0, {**CRASHED, "rear": 0.15})
    assert len(rig.crashes) == 1
    assert [c for c in rig.cmds if c.linear.x != 0.0] == []
    assert node.controller.steps_skipped == 3


def test_rear_blocked_during_the_second_step_cuts_it_short(ros_context, executor, spin_until, tmp_path):
    node, rig = start(ros_context, executor, spin_until, tmp_path / "log.csv")
    config = node.controller.config
    pause_ticks = round(config.pause_before / PERIOD)
    step_ticks = round(config.step_duration / PERIOD)
    t = drive(rig, spin_until, 1.0, pause_ticks + step_ticks + 2, CRASHED, expect_command=True)
    recover(node, rig, spin_until, t, {**CRASHED, "rear": 0.10})
    assert len([c for c in rig.cmds if c.linear.x < 0.0]) == step_ticks + 2
    assert (node.controller.steps_reversed, node.controller.steps_skipped) == (2, 1)


def test_restart_continues_the_log_numbering(ros_context, executor, spin_until, tmp_path):
    log = tmp_path / "crash_log.csv"
    log_rows_before = [(0.0, 3.0), (5.0, 6.5)]
    from qpicar_ros.core.crashlog import CrashLogWriter

    writer = CrashLogWriter(log)
    for start_time, end_time in log_rows_before:
        writer.append(start_time, end_time)
    node, rig = start(ros_context, executor, spin_until, log)
    recover(node, rig, spin_until, 1.0)
    assert decode_record(CrashEvent, rig.crashes[0]).episode == 3
    assert [r.episode for r in read_crash_log(log)] == [1, 2, 3]


def test_same_seed_same_reverse_steerings(ros_context, executor, spin_until, tmp_path):
    node, rig = start(ros_context, executor, spin_until, tmp_path / "log.csv", seed=42)
    recover(node, rig, spin_until, 1.0)
    from qpicar_ros.core.recovery import RecoveryController

    expected = RecoveryController(node.controller.config, seed=42)
    expected.tick(0.0, CRASHED)
    assert node.controller.steerings == expected.steerings


def test_parameters_shape_the_recovery_and_are_read_only(ros_context, executor, spin_until, tmp_path):
    node, rig = start(ros_context, executor, spin_until, tmp_path / "log.csv", reverse_steps=2, step_duration=0.3,
                      pause_before=0.2, pause_after=0.0, reverse_speed=0.1)
    recover(node, rig, spin_until, 1.0)
    reverse = [c for c in rig.cmds if c.linear.x < 0.0]
    assert len(reverse) == 2 * 3 and all(c.linear.x == pytest.approx(-0.1) for c in reverse)
    assert len(rig.cmds) == 2 + 6 + 1  # pause, two steps, the end tick
    result = node.set_parameters([Parameter("step_duration", value=1.0)])[0]
    assert not result.successful
