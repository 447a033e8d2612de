"""The reward against msg_notes/facts.md, and the epsilon schedule."""
import pytest

from qpicar_ros.learning.reward import reward
from qpicar_ros.learning.schedule import EpsilonSchedule


@pytest.mark.parametrize(
    "levels, expected",
    [
        ((2, 2, 2, 2, 2), 25 * 5),  # open space everywhere
        ((-1, -1, -1, -1, -1), -100 * 3 - 20 * 2),  # touching everywhere
        ((0, 0, 0, 0, 0), 5 * 3 - 20 * 2),  # side level 0 is "anything else": -20
        ((1, 1, 1, 1, 1), 15 * 5),
        ((2, -1, 1, 2, 0), 25 - 100 + 15 + 25 - 20),  # front crash, left far, right near
        ((0, 1, 2, 1, 2), 5 + 15 + 25 + 15 + 25),
    ],
)
def test_reward_matches_facts_table(levels, expected):
    assert reward(levels) == expected


def test_reward_uses_sensor_order_left_diag_front_right_diag_left_right():
    # The same multiset of levels scores differently on front and side sensors.
    assert reward((0, 2, 2, 2, 2)) == 5 + 25 * 4
    assert reward((2, 2, 2, 0, 2)) == 25 * 4 - 20


def test_reward_refuses_wrong_length():
    with pytest.raises(ValueError):
        reward((2, 2, 2, 2))


def test_epsilon_schedule_decays_linearly_per_episode_to_floor():
    s = EpsilonSchedule(start=0.7, decay=0.005, floor=0.005)
    assert s.value(0) == 0.7
    assert s.value(1) == pytest.approx(0.695)
    assert s.value(100) == pytest.approx(0.2)
    assert s.value(139) == pytest.approx(0.005)
    assert s.value(10_000) == 0.005


@pytest.mark.parametrize("kwargs", [{"floor": 0.8}, {"start": 1.5}, {"decay": -0.1}])
def test_epsilon_schedule_refuses_nonsense(kwargs):
    with pytest.raises(ValueError):
        EpsilonSchedule(**kwargs)


# Levels of the three behaviours the issue names (STATE_SENSORS order: left_diag, front, right_diag, left, right).
SPINNING_AT_CENTRE = (2, 2, 2, 2, 2)  # every sonar far (the learned policies' circling too)
LAP_ALONG_WALL = (2, 2, 1, 2, 1)  # wall on the right at 20-32 cm, its diagonal too, driving forward


def test_original_reward_makes_spinning_in_place_optimal():
    from qpicar_ros.learning.reward import REWARDS
    original = REWARDS["original"]
    assert original(0, SPINNING_AT_CENTRE) == 125.0  # 5 x 25: the most any step can earn
    assert original(1, LAP_ALONG_WALL) == 25 + 25 + 15 + 25 + 15 == 105.0  # less than spinning


def test_report_text_reward_prefers_forward_to_turning_and_a_lap_to_spinning():
    from qpicar_ros.learning.reward import FORWARD_REWARD, TURN_REWARD, report_text_reward
    assert report_text_reward(0, SPINNING_AT_CENTRE) == report_text_reward(2, SPINNING_AT_CENTRE) == TURN_REWARD == 0
    assert report_text_reward(1, SPINNING_AT_CENTRE) == FORWARD_REWARD == 10  # forward earns the most
    forward, turn = report_text_reward(1, LAP_ALONG_WALL), report_text_reward(2, LAP_ALONG_WALL)
    assert (forward, turn) == (10 - 1 - 1, 0 - 1 - 1)
    assert (forward + turn) / 2 == 3 > 0  # a lap of half forward, half right turns beats spinning (0 per step)
    # Nearer the crash distance the penalty grows: level 0 on the right, then a crash level on the front.
    assert report_text_reward(1, (2, 2, 0, 2, 0)) == 10 - 5 - 5
    assert report_text_reward(1, (2, -1, 0, 2, 0)) == 10 - 100 - 10
    with pytest.raises(ValueError):
        report_text_reward(1, (2, 2))
