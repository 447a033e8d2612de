"""Baseline policies and driving metrics (qpicar_ros/learning/baselines.py, sim_bridge/reports/driving_metrics.py)."""
import math

import pytest

from qpicar_ros.learning.baselines import BASELINES, reactive_action
from sim_bridge.reports.driving_metrics import COVERAGE_CELL, arena_cells, driving_metrics

LEFT, FORWARD, RIGHT = 0, 1, 2


@pytest.mark.parametrize("levels, action", [
    ((2, 2, 2, 2, 2), FORWARD),  # open space: straight
    ((0, 2, 2, 2, 2), RIGHT),  # left diagonal nearer: turn away, right
    ((2, 2, 1, 2, 2), LEFT),
    ((1, 1, 1, 2, 0), LEFT),  # diagonals equal, front near: toward the freer side (left)
    ((1, 2, 1, 0, 2), RIGHT),
    ((2, 0, 2, 2, 2), LEFT),  # wall straight ahead, sides equal: left on a tie
])
def test_reactive_controller(levels, action):
    assert reactive_action(levels) == action
    assert BASELINES["reactive"]()(levels) == action


def test_random_and_full_left_baselines():
    assert {BASELINES["full_left"]()((2, 2, 2, 2, 2)) for _ in range(10)} == {LEFT}
    a, b = BASELINES["random"](seed=3), BASELINES["random"](seed=3)
    draws = [a(None) for _ in range(300)]
    assert draws == [b(None) for _ in range(300)]
    assert min(draws.count(k) for k in range(3)) > 70  # about 100 each


def test_metrics_of_a_circle_around_the_centre():
    # Two counter-clockwise laps on a 0.3 m circle: 2 laps, 0.725 - 0.3 m from the wall.
    poses = [(0.3 * math.cos(2 * math.pi * k / 100), 0.3 * math.sin(2 * math.pi * k / 100), 0.0) for k in range(201)]
    m = driving_metrics(poses, [FORWARD] * 150 + [LEFT] * 50, arena_radius=0.725)
    assert m.laps == pytest.approx(2.0)
    assert m.mean_wall_distance == pytest.approx(0.425)
    assert m.forward_share == 0.75
    # The circle crosses about 2 pi 0.3 / 0.05 = 38 cells (a few more at the diagonals) of the arena's ~660.
    assert arena_cells(0.725) == pytest.approx(math.pi * 0.725 ** 2 / COVERAGE_CELL ** 2, rel=0.03)
    assert 38 / arena_cells(0.725) < m.coverage < 60 / arena_cells(0.725)


def test_spinning_in_place_makes_no_lap_and_covers_one_cell():
    m = driving_metrics([(0.01, 0.01, 0.1 * k) for k in range(50)], [LEFT] * 50, arena_radius=0.725)
    assert (m.laps, m.forward_share) == (0.0, 0.0)
    assert m.coverage == 1 / arena_cells(0.725)
    assert math.isnan(driving_metrics([], [], 0.725).mean_wall_distance)
