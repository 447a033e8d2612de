"""The report's reward (original code, both algorithms): a sum over the five state sensors of the next state.

Front sensors (left diagonal, front, right diagonal): level -1, 0, 1, 2 give -100, 5, 15, 25.
Side sensors (left, right): level 2 gives 25, level 1 gives 15, anything else -20.
"""
from collections.abc import Sequence

from qpicar_ros.layout import FRONT_SENSORS, STATE_SENSORS

FRONT_REWARD = {-1: -100.0, 0: 5.0, 1: 15.0, 2: 25.0}
SIDE_REWARD = {2: 25.0, 1: 15.0}
SIDE_OTHERWISE = -20.0


def reward(next_levels: Sequence[int]) -> float:
    """Reward of arriving in the state with these five levels (STATE_SENSORS order)."""
    if len(next_levels) != len(STATE_SENSORS):
        raise ValueError(f"expected {len(STATE_SENSORS)} levels, got {len(next_levels)}")
    total = 0.0
    for name, lv in zip(STATE_SENSORS, next_levels, strict=True):
        if name in FRONT_SENSORS:
            total += FRONT_REWARD[lv]
        else:
            total += SIDE_REWARD.get(lv, SIDE_OTHERWISE)
    return total
