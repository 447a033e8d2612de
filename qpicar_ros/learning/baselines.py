"""Baseline policies on the learners' own input, the five state levels (no ROS).

    policy = BASELINES["reactive"](seed=0)
    action = policy(levels)          # levels in STATE_SENSORS order (qpicar_ros.core.discretise.levels)

random: a uniformly random action every step. full_left: always action 0 (sensorless: the original DQN's greedy
action, see sim_bridge/calibration.py). reactive: a hand-written controller: turn away from the nearer front
diagonal; when both diagonals are equally near and the front is not far, turn toward the freer side (left on a
tie); straight otherwise.
"""
from collections.abc import Callable, Sequence

import numpy as np

from qpicar_ros.core.discretise import LEVEL_FAR
from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT, STATE_SENSORS

Policy = Callable[[Sequence[int]], int]
_I = {name: i for i, name in enumerate(STATE_SENSORS)}


def random_policy(seed: int | None = 0) -> Policy:
    rng = np.random.default_rng(seed)
    return lambda _levels: int(rng.integers(0, 3))


def full_left_policy(seed: int | None = 0) -> Policy:
    return lambda _levels: ACTION_LEFT


def reactive_action(levels: Sequence[int]) -> int:
    """Turn away from the nearer front diagonal, else toward the freer side if the front is not far, else forward."""
    left_diag, right_diag = levels[_I["left_diag"]], levels[_I["right_diag"]]
    if left_diag < right_diag:
        return ACTION_RIGHT
    if right_diag < left_diag:
        return ACTION_LEFT
    if levels[_I["front"]] < LEVEL_FAR or left_diag < LEVEL_FAR:
        return ACTION_RIGHT if levels[_I["right"]] > levels[_I["left"]] else ACTION_LEFT
    return ACTION_FORWARD


def reactive_policy(seed: int | None = 0) -> Policy:
    return reactive_action


BASELINES: dict[str, Callable[..., Policy]] = {
    "random": random_policy,
    "full_left": full_left_policy,
    "reactive": reactive_policy,
}
