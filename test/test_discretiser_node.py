"""The discretiser node with real Range publishers on a sim clock, in one executor."""
import math

import pytest
from rclpy.parameter import Parameter
from sonar_rig import CLEAR, SIM_TIME, SonarRig, handled, published, timer_runs

from qpicar_ros.core.layout import (
    CMD_VEL_TOPIC,
    SONAR_BY_NAME,
    SONAR_MAX_RANGE,
    SONAR_MIN_RANGE,
    SONAR_SET_TOPIC,
    STATE_SENSORS,
    STATE_TOPIC,
)
from qpicar_ros.nodes.discretiser_node import DiscretiserNode
from qpicar_ros.ros.messages import decode_state

PERIOD = 0.1


@pytest.fixture
def graph(ros_context, executor, spin_until):
    node = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    rig = SonarRig(ros_context)
    executor.add_node(node)
    executor.add_node(rig)
    assert spin_until(lambda: rig.connected(STATE_TOPIC, CMD_VEL_TOPIC, "/diagnostics"))
    return node, rig


def tick(rig, spin_until, t, ranges=CLEAR, expect_state=True):
    """One sim tick: /clock, then the sonars; wait for the state it should produce."""
    before = len(rig.states)
    rig.publish_clock(t)
    rig.publish_ranges(t, ranges)
    if expect_state:
        assert spin_until(lambda: len(rig.states) > before), f"no state at t={t}"
    return before


def test_six_sonars_give_one_state_with_levels_crash_flag_and_stamp(graph, spin_until):
    node, rig = graph
    ranges = {"left_diag": 0.25, "front": 0.12, "right_diag": 0.19, "left": math.inf, "right": -math.inf,
              "rear": 0.5}
    tick(rig, spin_until, 3.25, ranges)
    record = decode_state(rig.states[-1])
    assert record.levels == (1, -1, 0, 2, -1)
    assert record.crash is True
    assert (record.stamp_sec, record.stamp_nanosec) == (3, 250_000_000)
    tick(rig, spin_until, 3.35)
    assert decode_state(rig.states[-1]).levels == (2, 2, 2, 2, 2) and not decode_state(rig.states[-1]).crash
    assert len(rig.states) == 2 and node.states_published == 2  # one state per set, not per reading
    assert rig.cmds == []  # with fresh data the discretiser never commands


def test_sets_named_by_sonar_set_group_right_with_the_topics_out_of_order(graph, spin_until):
    """Each reading stamped with its capture time; the tick's sonar/set says which readings make its state,
    whichever of the set and the readings comes first, and a held reading (same stamp) serves two ticks."""
    node, rig = graph
    names = tuple(CLEAR)
    capture_a = {n: 4.5 + 0.05 * i for i, n in enumerate(names)}  # the round robin: six different times
    near = {**CLEAR, "front": 0.15}
    sets = handled(node, SONAR_SET_TOPIC)
    rig.publish_clock(5.0)
    rig.publish_set(5.0, capture_a)  # the set first
    assert spin_until(lambda: sets.count == 1)
    assert rig.states == []  # its readings have not come
    rig.publish_ranges(5.0, near, capture_a)
    assert spin_until(lambda: len(rig.states) == 1)
    record = decode_state(rig.states[-1])
    assert record.stamp_ns == 5_000_000_000 and record.levels[STATE_SENSORS.index("front")] == 0
    # Tick 5.25: front held (its stamp and value again), the rest pinged anew; tick 5.5's readings come before
    # 5.25's set: the 5.25 state is made of 5.25's readings, not of the newer ones.
    capture_b = {**{n: t + 0.3 for n, t in capture_a.items()}, "front": capture_a["front"]}
    capture_c = {n: t + 0.6 for n, t in capture_a.items()}
    rig.publish_clock(5.25)
    rig.publish_ranges(5.25, {**CLEAR, "front": 0.15, "left": 0.15}, capture_b)
    rig.publish_ranges(5.5, {**CLEAR, "left": 0.3}, capture_c)
    assert spin_until(lambda: handled_all(node, rig))
    assert len(rig.states) == 1  # no sonar/set for them yet: no state
    rig.publish_set(5.25, capture_b)
    assert spin_until(lambda: len(rig.states) == 2)
    record = decode_state(rig.states[-1])
    assert record.stamp_ns == 5_250_000_000
    assert record.levels[STATE_SENSORS.index("front")] == 0 and record.levels[STATE_SENSORS.index("left")] == 0
    rig.publish_clock(5.5)
    rig.publish_set(5.5, capture_c)
    assert spin_until(lambda: len(rig.states) == 3)
    record = decode_state(rig.states[-1])
    assert record.stamp_ns == 5_500_000_000
    assert record.levels[STATE_SENSORS.index("front")] == 2 and record.levels[STATE_SENSORS.index("left")] == 1
    assert node.input.sonars.incomplete_sets == 0 and node.input.sonars.late_sets == 0


def handled_all(node, rig) -> bool:
    """Every reading the rig published has reached the node's input."""
    return all(node.input.health[name].valid + node.input.health[name].invalid >= 3 for name in rig.range_pubs)


def test_invalid_reading_is_counted_and_not_used(graph, spin_until):
    node, rig = graph
    tick(rig, spin_until, 1.0, {**CLEAR, "front": 0.15})
    tick(rig, spin_until, 1.1, {**CLEAR, "front": math.nan})
    assert decode_state(rig.states[-1]).levels[STATE_SENSORS.index("front")] == 0  # last valid front stands
    tick(rig, spin_until, 1.2, {**CLEAR, "front": 3.5})  # above max_range: invalid
    tick(rig, spin_until, 1.3, {**CLEAR, "front": -0.3})  # negative: invalid
    assert node.input.health["front"].invalid == 3 and node.input.health["front"].valid == 1


def test_stale_sensor_stops_the_car_and_publishes_no_state(graph, spin_until):
    node, rig = graph
    t = 0.0
    for _ in range(3):
        tick(rig, spin_until, t)
        t += PERIOD
    states = len(rig.states)
    no_front = {k: v for k, v in CLEAR.items() if k != "front"}
    tick_handled = handled(node, "/clock", *(SONAR_BY_NAME[n].topic for n in no_front))
    while t < 1.0:  # the front sonar falls silent for 0.8 s
        before = tick_handled.count
        rig.publish_clock(t)
        rig.publish_ranges(t, no_front)
        assert spin_until(lambda n=before: tick_handled.count == n + 1 + len(no_front)), f"tick {t} not handled"
        t += PERIOD
    assert spin_until(lambda: rig.cmds), "no stop command while stale"
    assert all(c.linear.x == 0.0 and c.angular.z == 0.0 for c in rig.cmds)
    assert len(rig.states) == states  # no state while stale
    assert node.stale_stops >= 1
    assert spin_until(lambda: any(
        s.name.endswith("sonar/front") and s.level == s.ERROR for a in rig.diagnostics for s in a.status))

    tick(rig, spin_until, t)  # fresh data returns
    stops = len(rig.cmds)
    for _ in range(5):
        t += PERIOD
        tick(rig, spin_until, t)
    assert len(rig.cmds) == stops  # and the stale stop stops


def test_never_heard_sensors_are_stale_after_the_timeout(graph, spin_until):
    node, rig = graph
    clock, stale_checks = handled(node, "/clock"), timer_runs(node, node.get_parameter("stale_check_period").value)
    stops = published(node, CMD_VEL_TOPIC)
    rig.publish_clock(10.0)
    assert spin_until(lambda: clock.count == 1)
    checks = stale_checks.count
    assert spin_until(lambda: stale_checks.count > checks)  # the stale check ran at 10.0 s
    assert stops.count == 0 and rig.cmds == []
    rig.publish_clock(10.6)
    assert spin_until(lambda: rig.cmds)
    assert rig.states == []


def test_diagnostics_report_each_sensor(graph, spin_until):
    node, rig = graph
    tick(rig, spin_until, 0.0)
    tick(rig, spin_until, 0.1, {**CLEAR, "rear": math.nan})
    for i in range(2, 11):  # to the first diagnostics at 1.0 s
        tick(rig, spin_until, i * PERIOD)
    assert spin_until(lambda: rig.diagnostics)
    statuses = {s.name: s for s in rig.diagnostics[-1].status}
    assert {f"discretiser: sonar/{n}" for n in CLEAR} <= set(statuses)
    rear = {kv.key: kv.value for kv in statuses["discretiser: sonar/rear"].values}
    assert rear["invalid"] == "1" and int(rear["valid"]) >= 9  # the timer may fire before the 1.0 s set
    assert statuses["discretiser: sonar/rear"].level == statuses["discretiser: sonar/rear"].WARN
    assert "discretiser: state" in statuses


def test_thresholds_are_validated_and_changeable(graph, spin_until):
    node, rig = graph
    result = node.set_parameters([Parameter("near_distance", value=0.05)])[0]
    assert not result.successful and "ascending" in result.reason
    assert node.set_parameters([Parameter("far_distance", value=0.60)])[0].successful
    tick(rig, spin_until, 0.0, {**CLEAR, "front": 0.5})
    assert decode_state(rig.states[-1]).levels[STATE_SENSORS.index("front")] == 1


def test_bad_thresholds_refuse_to_start(ros_context):
    with pytest.raises(ValueError, match="ascending"):
        DiscretiserNode(context=ros_context, parameter_overrides=[Parameter("crash_distance", value=0.25)])


def test_readings_from_set_take_the_state_from_sonar_set_alone(ros_context, executor, spin_until):
    """readings_from_set:=true (the sim graph): no Range subscriptions; a sonar/set with its readings makes the
    state the six Ranges of the first test make; a set of stamps only is counted malformed, no state."""
    node = DiscretiserNode(context=ros_context, parameter_overrides=[
        *SIM_TIME, Parameter("readings_from_set", value=True)])
    rig = SonarRig(ros_context)
    executor.add_node(node)
    executor.add_node(rig)
    assert spin_until(lambda: rig.set_pub.get_subscription_count() == 1 and rig.count_publishers(STATE_TOPIC) == 1)
    assert not any(p.get_subscription_count() for p in rig.range_pubs.values())
    ranges = {"left_diag": 0.25, "front": 0.12, "right_diag": 0.19, "left": math.inf, "right": -math.inf,
              "rear": 0.5}
    rig.publish_clock(3.25)
    rig.publish_set(3.25, dict.fromkeys(ranges, 3.25), ranges)
    assert spin_until(lambda: len(rig.states) == 1)
    record = decode_state(rig.states[-1])
    assert (record.levels, record.crash, record.stamp_sec, record.stamp_nanosec) == ((1, -1, 0, 2, -1), True, 3,
                                                                                      250_000_000)
    sets = handled(node, SONAR_SET_TOPIC)
    rig.publish_clock(3.5)
    rig.publish_set(3.5, dict.fromkeys(ranges, 3.5))  # stamps only
    assert spin_until(lambda: sets.count == 1)
    assert node.sonars.sets.malformed == 1 and len(rig.states) == 1


def test_readings_in_state_carry_the_sets_readings_of_the_state_sonars_exactly(ros_context, executor, spin_until):
    """readings_in_state:=true with readings_from_set (the sim graph): each state carries its set's readings of the
    five state sonars, float32-exact, REP 117's infinities too, with their capture stamps and the range limits, as
    an input=car agent's readings_from_state takes them; the levels are the plain layout's."""
    import numpy as np

    from qpicar_ros.ros.messages import decode_state_readings

    node = DiscretiserNode(context=ros_context, parameter_overrides=[
        *SIM_TIME, Parameter("readings_from_set", value=True), Parameter("readings_in_state", value=True)])
    rig = SonarRig(ros_context)
    executor.add_node(node)
    executor.add_node(rig)
    assert spin_until(lambda: rig.set_pub.get_subscription_count() == 1 and rig.count_publishers(STATE_TOPIC) == 1)
    ranges = {"left_diag": 0.3, "front": 0.12, "right_diag": 0.19, "left": math.inf, "right": -math.inf,
              "rear": 0.5}
    ranges = {name: float(np.float32(v)) for name, v in ranges.items()}  # a Range's float32, as the sim sends
    captures = {name: 3.25 - 0.01 * i for i, name in enumerate(ranges)}
    rig.publish_clock(3.25)
    rig.publish_set(3.25, captures, ranges)
    assert spin_until(lambda: len(rig.states) == 1)
    record, sonar_set = decode_state_readings(rig.states[-1])
    assert record == decode_state(rig.states[-1]) and record.levels == (1, -1, 0, 2, -1) and record.crash
    assert sonar_set.tick_ns == record.stamp_ns == 3_250_000_000
    assert sonar_set.readings == {n: ranges[n] for n in STATE_SENSORS}  # exact, not approximately
    assert sonar_set.captures == {n: round(captures[n] * 1e9) for n in STATE_SENSORS}
    assert sonar_set.range_limits == (float(np.float32(SONAR_MIN_RANGE)), float(np.float32(SONAR_MAX_RANGE)))


def test_sonar_set_messages_round_trip_and_a_malformed_one_is_counted_not_used(graph, spin_until):
    from std_msgs.msg import Float64MultiArray

    from qpicar_ros.ros.messages import SonarSetEncoder, decode_sonar_set

    # Seconds and nanoseconds apart, so wall-clock stamps (1.7e18 ns) stay exact in float64; None: not in the set.
    captures = {"left_diag": 5_052_000_000, "front": 1_234_567_891, "right_diag": None, "left": 0, "right": 7,
                "rear": 1_797_445_887_336_406_810}
    msg = SonarSetEncoder().encode(1_250_000_000, captures)
    assert list(msg.data[:4]) == [1.0, 250_000_000.0, 5.0, 52_000_000.0] and math.isnan(msg.data[6])
    assert decode_sonar_set(msg).tick_ns == 1_250_000_000 and decode_sonar_set(msg).captures == captures
    msg.data = [*msg.data[:4], 0.5, *msg.data[5:]]
    with pytest.raises(ValueError, match="not a stamp"):
        decode_sonar_set(msg)
    node, rig = graph
    sets = handled(node, SONAR_SET_TOPIC)
    rig.set_pub.publish(Float64MultiArray(data=[1.0, 0.0]))  # another layout
    assert spin_until(lambda: sets.count == 1)
    assert node.sonars.sets.malformed == 1 and not node.input.sonars.by_tick  # not used: still grouping by equal stamps
    tick(rig, spin_until, 2.0)
