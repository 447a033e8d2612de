"""Discretisation table, REP 117 input, crash rule, state index and sonar input: no ROS."""
import itertools
import math

import numpy as np
import pytest

from qpicar_ros.core.discretise import N_STATES, Thresholds, is_crash, level, levels, state_index
from qpicar_ros.core.layout import SONAR_MAX_RANGE, SONAR_MIN_RANGE, SONAR_NAMES, STATE_SENSORS
from qpicar_ros.core.sonar_input import SonarInput, SonarSet, capture_stamps, valid_range

TH = Thresholds()
EPS = 0.001  # 1 mm: the first distance past a boundary


@pytest.mark.parametrize(
    ("distance", "expected"),
    [
        (-math.inf, -1),  # REP 117: too close to measure
        (0.02, -1),
        (0.12, -1),  # crash distance itself: crash
        (0.12 + EPS, 0),
        (0.20, 0),
        (0.20 + EPS, 1),
        (0.32, 1),
        (0.32 + EPS, 2),
        (2.55, 2),
        (math.inf, 2),  # REP 117: nothing within range
    ],
)
def test_level_table_at_every_boundary(distance, expected):
    assert level(distance, TH) == expected


def test_boundaries_hold_through_float32_range_messages():
    # Range.range is float32: 0.20 arrives as 0.2000000030 and must still be level 0; 0.12 - 0.05 is
    # 0.0699999 in float64 and a 7 cm diagonal must still crash.
    f32 = lambda d: float(np.float32(d))  # noqa: E731
    assert [level(f32(d), TH) for d in (0.12, 0.20, 0.32)] == [-1, 0, 1]
    assert is_crash(far(left_diag=f32(0.07)), TH) and is_crash(far(right_diag=0.07), TH)


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (math.nan, None),
        (-0.5, None),
        (0.01, None),  # below min_range
        (2.60, None),  # above max_range
        (SONAR_MIN_RANGE, SONAR_MIN_RANGE),
        (SONAR_MAX_RANGE, SONAR_MAX_RANGE),
        (0.5, 0.5),
        (math.inf, math.inf),
        (-math.inf, -math.inf),
    ],
)
def test_valid_range_follows_rep117(value, expected):
    assert valid_range(value, SONAR_MIN_RANGE, SONAR_MAX_RANGE) == expected


@pytest.mark.parametrize(
    "bad", [dict(crash=0.2, near=0.12), dict(crash=0.0), dict(far=0.2), dict(corner_margin=0.12), dict(crash=-1.0)]
)
def test_thresholds_must_be_positive_and_ascending(bad):
    with pytest.raises(ValueError):
        Thresholds(**bad)


def far(**overrides):
    return {**dict.fromkeys(SONAR_NAMES, 1.0), **overrides}


@pytest.mark.parametrize(
    ("ranges", "crash"),
    [
        (far(), False),
        (far(front=0.12), True),
        (far(front=0.13), False),
        (far(front=-math.inf), True),
        (far(left_diag=0.07), True),  # 12 cm minus the 5 cm corner margin
        (far(right_diag=0.07), True),
        (far(left_diag=0.08), False),
        (far(right_diag=0.11), False),  # level -1 but no crash: diagonals have the margin
        (far(left=0.03, right=0.03, rear=0.03), False),  # sides and rear never crash
        (far(front=math.inf, left_diag=math.inf), False),
    ],
)
def test_crash_rule_of_the_report(ranges, crash):
    assert is_crash(ranges, TH) is crash


def test_crash_rule_follows_the_thresholds():
    th = Thresholds(crash=0.15, near=0.25, far=0.40, corner_margin=0.0)
    assert is_crash(far(front=0.15), th) and is_crash(far(left_diag=0.15), th)
    assert not is_crash(far(front=0.16, left_diag=0.16), th)


def test_levels_are_in_the_reports_order():
    ranges = far(left_diag=0.10, front=0.15, right_diag=0.25, left=0.5, right=math.inf, rear=0.01)
    assert STATE_SENSORS == ("left_diag", "front", "right_diag", "left", "right")
    assert levels(ranges, TH) == (-1, 0, 1, 2, 2)


def test_state_index_is_base3_with_left_diag_most_significant():
    assert state_index((0, 0, 0, 0, 0)) == 0
    assert state_index((0, 0, 0, 0, 1)) == 1
    assert state_index((1, 0, 0, 0, 0)) == 81
    assert state_index((2, 1, 0, 2, 1)) == 2 * 81 + 1 * 27 + 0 * 9 + 2 * 3 + 1
    assert state_index((2, 2, 2, 2, 2)) == N_STATES - 1 == 242
    assert state_index((-1, 2, -1, -1, 0)) == state_index((0, 2, 0, 0, 0))  # "too near" indexes as level 0
    all_states = {state_index(s) for s in itertools.product((0, 1, 2), repeat=5)}
    assert all_states == set(range(N_STATES))


def test_sonar_set_completes_when_every_required_sensor_reported_with_one_stamp():
    sonars = SonarSet(("front", "rear"))
    sonars.update("front", 0.5, 10)
    assert not sonars.complete()
    sonars.update("rear", 0.7, 10)
    assert sonars.complete()
    assert sonars.take() == ({"front": 0.5, "rear": 0.7}, 10)
    assert not sonars.complete()  # handed out once
    sonars.update("front", 0.4, 13)
    sonars.arrived("rear", 13)  # invalid reading: counts, previous value stands
    assert sonars.take() == ({"front": 0.4, "rear": 0.7}, 13)


def test_sonar_set_never_mixes_two_ticks_when_one_topic_lags():
    # The front of tick 1 is read after the other sensors of tick 2 have started tick 2's set: it is late,
    # and tick 2's set waits for tick 2's front instead of using tick 1's.
    sonars = SonarSet(("front", "rear"))
    sonars.update("rear", 0.7, 1)
    sonars.update("rear", 0.6, 2)
    sonars.update("front", 0.10, 1)
    assert not sonars.complete() and sonars.late == 1
    sonars.update("front", 0.30, 2)
    assert sonars.take() == ({"front": 0.30, "rear": 0.6}, 2)


def test_sonar_set_never_completes_without_a_valid_reading():
    sonars = SonarSet(("front",))
    sonars.arrived("front", 1)
    assert not sonars.complete()


def test_a_sonar_set_message_names_each_sensors_reading_by_its_capture_stamp():
    # The board pings in turn: tick 100's readings were captured at 91 (front) and 97 (rear); the front of
    # tick 110 is held (not pinged since), so it repeats stamp 91 and its value.
    sonars = SonarSet(("front", "rear"))
    sonars.update("front", 0.5, 91)
    sonars.update("rear", 0.7, 97)
    assert not sonars.complete()  # no sonar/set yet: the readings alone do not say which tick they belong to
    assert sonars.tick(100, {"front": 91, "rear": 97})
    assert sonars.by_tick and sonars.take() == ({"front": 0.5, "rear": 0.7}, 100)  # the tick's stamp
    assert sonars.tick(110, {"front": 91, "rear": 104})
    sonars.update("front", 0.5, 91)
    assert not sonars.complete()  # rear's reading of 104 has not come
    sonars.arrived("rear", 104)  # an invalid reading completes it, the last valid value standing in
    assert sonars.take() == ({"front": 0.5, "rear": 0.7}, 110)


def test_a_reading_is_stamped_with_its_capture_time_and_never_before_the_clock_started():
    # 0.3 s exactly; a ping of the board before the World's time 0 is stamped 0 (ROS time is never negative).
    assert capture_stamps({"front": 0.3, "rear": -0.05, "left": 0.0}) == {"front": 300_000_000, "rear": 0, "left": 0}


def test_the_first_sonar_set_does_not_hand_out_a_tick_already_taken_by_equal_stamps():
    # The first tick's readings all stamped 0 (ideal, or pings before time 0) complete a set by equal stamps
    # before the first sonar/set comes; that set names the same tick: no second state for it.
    sonars = SonarSet(("front", "rear"))
    sonars.update("front", 0.5, 0)
    sonars.update("rear", 0.7, 0)
    assert sonars.take() == ({"front": 0.5, "rear": 0.7}, 0)
    assert sonars.tick(0, {"front": 0, "rear": 0}) and not sonars.complete()
    # The next tick: front's reading another ping from before time 0 (stamped 0 too), rear pinged at 0.1 s. Its
    # set overtakes the new front reading: it waits for it rather than take the first tick's.
    sonars.update("rear", 0.6, 100_000_000)
    assert sonars.tick(250_000_000, {"front": 0, "rear": 100_000_000}) and not sonars.complete()
    sonars.update("front", 0.4, 0)
    assert sonars.take() == ({"front": 0.4, "rear": 0.6}, 250_000_000)


def test_sonar_sets_group_right_whatever_order_the_topics_arrive_in():
    sonars = SonarSet(("front", "rear"))
    assert sonars.tick(200, {"front": 190, "rear": 195})  # the set overtakes its readings
    sonars.update("rear", 0.6, 195)
    sonars.update("front", 0.9, 205)  # tick 210's front, early: kept, not mixed into tick 200
    assert not sonars.complete()
    sonars.update("front", 0.3, 190)
    assert sonars.take() == ({"front": 0.3, "rear": 0.6}, 200)
    sonars.update("rear", 0.4, 207)
    assert sonars.tick(210, {"front": 205, "rear": 207})
    assert sonars.take() == ({"front": 0.9, "rear": 0.4}, 210)
    assert not sonars.tick(205, {"front": 205, "rear": 207}) and sonars.late_sets == 1  # older than the newest
    assert sonars.tick(220, {"front": 215, "rear": 217})
    assert sonars.tick(230, {"front": 225, "rear": 227}) and sonars.incomplete_sets == 1  # 220 never completed
    assert sonars.tick(230, {"front": 225, "rear": 227}) and sonars.incomplete_sets == 1  # the same set again
    sonars.update("front", 0.2, 225)
    sonars.update("rear", 0.1, 227)
    assert sonars.take() == ({"front": 0.2, "rear": 0.1}, 230)


def test_a_sensor_without_a_reading_in_the_set_leaves_it_incomplete():
    sonars = SonarSet(("front", "rear"))
    sonars.update("front", 0.5, 8)
    sonars.update("rear", 0.5, 9)
    assert sonars.tick(10, {"front": 8, "rear": None})  # the driver could not read rear in this poll
    assert not sonars.complete()


def test_sonar_input_refuses_a_set_stamped_far_from_the_clock_and_forgets_a_set_from_the_future():
    sonar_input = SonarInput(("front",), ("front",), stale_timeout=1.0)
    sonar_input.reading("front", 1.0, SONAR_MIN_RANGE, SONAR_MAX_RANGE, 9_500_000_000, 10.0)
    assert sonar_input.sonar_set(10_000_000_000, {"front": 9_500_000_000}, 10.0)
    assert sonar_input.take_fresh(10.0) == ({"front": 1.0}, 10_000_000_000)
    sonar_input.reading("front", 1.5, SONAR_MIN_RANGE, SONAR_MAX_RANGE, 9_700_000_000, 10.2)
    assert not sonar_input.sonar_set(20_000_000_000, {"front": 9_700_000_000}, 10.2)  # 9.8 s ahead of the clock
    assert sonar_input.bad_sets == 1 and sonar_input.take_fresh(10.2) is None
    # The simulator restarted: its clock (and stamps) begin again near 0, and the old set would hold them late.
    sonar_input.reading("front", 2.0, SONAR_MIN_RANGE, SONAR_MAX_RANGE, 100_000_000, 0.25)
    assert sonar_input.sonar_set(250_000_000, {"front": 100_000_000}, 0.25)
    assert sonar_input.take_fresh(0.25) == ({"front": 2.0}, 250_000_000)


def feed(sonar_input, now, stamp, value=1.0, names=SONAR_NAMES):
    for name in names:
        sonar_input.reading(name, value, SONAR_MIN_RANGE, SONAR_MAX_RANGE, stamp, now)


def test_sonar_input_hands_out_fresh_sets_and_counts_invalid_readings():
    sonar_input = SonarInput(STATE_SENSORS, SONAR_NAMES, stale_timeout=0.5)
    feed(sonar_input, now=1.0, stamp=100)
    ranges, stamp = sonar_input.take_fresh(1.0)
    assert stamp == 100 and ranges["front"] == 1.0
    assert sonar_input.take_fresh(1.0) is None  # nothing new
    feed(sonar_input, now=1.1, stamp=101, names=("left_diag", "right_diag", "left", "right", "rear"))
    assert not sonar_input.reading("front", math.nan, SONAR_MIN_RANGE, SONAR_MAX_RANGE, 101, 1.1)
    ranges, _ = sonar_input.take_fresh(1.1)
    assert ranges["front"] == 1.0  # NaN not used: the last valid reading stands
    health = sonar_input.health["front"]
    assert (health.valid, health.invalid, math.isnan(health.last_value)) == (1, 1, True)


def test_sonar_input_goes_stale_and_recovers():
    sonar_input = SonarInput(STATE_SENSORS, SONAR_NAMES, stale_timeout=0.5)
    feed(sonar_input, now=1.0, stamp=1)
    assert sonar_input.stale(1.5) == ()  # exactly the timeout: not yet stale
    for t in (1.2, 1.4, 1.6):  # the rear keeps reporting only NaN
        feed(sonar_input, now=t, stamp=t, names=STATE_SENSORS)
        sonar_input.reading("rear", math.nan, SONAR_MIN_RANGE, SONAR_MAX_RANGE, t, t)
    assert sonar_input.stale(1.6) == ("rear",)
    assert sonar_input.take_fresh(1.6) is None  # a complete set, but a monitored sensor is stale
    feed(sonar_input, now=1.7, stamp=2)
    assert sonar_input.stale(1.7) == () and sonar_input.take_fresh(1.7) is not None


def test_a_sensor_never_heard_from_goes_stale_from_the_first_use():
    sonar_input = SonarInput(("front",), ("front", "rear"), stale_timeout=0.5)
    feed(sonar_input, now=100.0, stamp=100_000_000_000, names=("front",))
    assert sonar_input.stale(100.4) == ()
    feed(sonar_input, now=100.4, stamp=100_400_000_000, names=("front",))
    assert sonar_input.stale(100.6) == ("rear",)
    with pytest.raises(ValueError):
        SonarInput(("front",), ("rear",), stale_timeout=0.5)


def test_a_clock_going_back_does_not_hide_a_dead_sensor():
    sonar_input = SonarInput(("front",), ("front",), stale_timeout=0.5)
    feed(sonar_input, now=1000.0, stamp=0, names=("front",))
    assert sonar_input.stale(0.2) == ()  # the simulator restarted at 0: fresh from now on ...
    assert sonar_input.stale(0.8) == ("front",)  # ... and stale 0.5 s later, not 1000 s later
