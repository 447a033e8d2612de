"""What a learner sees of a state: a Q-table row index, or the DQN's five-number input vector."""
import math
from collections.abc import Mapping, Sequence

import numpy as np

from qpicar_ros.discretise import state_index
from qpicar_ros.layout import SONAR_MAX_RANGE, STATE_SENSORS
from qpicar_ros.sonar_input import SonarSet

STATE_ENCODING_VERSION = 1  # bump when state_index, the level table or the input vectors change
INPUTS = ("levels", "ranges")


def table_index(levels: Sequence[int]) -> int:
    return state_index(levels)


def level_vector(levels: Sequence[int]) -> np.ndarray:
    """The five levels as the network input, unscaled (-1..2), as the report fed its state vector."""
    return np.asarray(levels, dtype=np.float32)


def range_vector(ranges: Mapping[str, float]) -> np.ndarray:
    """The five ranges (m) normalised by the sonar's max range to [0, 1]; +inf (no echo) -> 1, -inf -> 0.

    NaN (invalid) also maps to 1: the discretiser never passes one, and "nothing seen" is its meaning.
    """
    out = np.empty(len(STATE_SENSORS), dtype=np.float32)
    for i, name in enumerate(STATE_SENSORS):
        r = ranges[name]
        if math.isnan(r) or r == math.inf:
            out[i] = 1.0
        else:
            out[i] = min(1.0, max(0.0, r / SONAR_MAX_RANGE))
    return out


class RangeLineup:
    """The ranges of the state sensors that belong to a state, lined up with it by stamps (input=ranges).

    Once a `sonar/set` came (`sonar_set`): the ranges of the set whose tick stamp the state carries, matched
    by capture stamps as the discretiser matches them (qpicar_ros.sonar_input.SonarSet). Before (a driver
    without `sonar/set`): the latest valid range of each sensor, which belongs to a state when every sensor
    has a reading no older than `window` seconds before the state's stamp. Stamps are integer nanoseconds.
    """

    def __init__(self, window: float):
        self.window_ns = round(window * 1e9)
        self.latest: dict[str, tuple[float, int]] = {}  # without sonar/set: name -> (range, stamp)
        self.sets = SonarSet(STATE_SENSORS)
        self._set: tuple[dict[str, float], int] | None = None  # (ranges, tick) of the newest complete set

    def update(self, name: str, distance: float | None, stamp_ns: int) -> None:
        """A reading of `name`; None (invalid) keeps the last valid range but counts as arrived."""
        if distance is None:
            self.sets.arrived(name, stamp_ns)
            if name not in self.latest:
                return
            distance = self.latest[name][0]
        else:
            self.sets.update(name, distance, stamp_ns)
        self.latest[name] = (distance, stamp_ns)

    def sonar_set(self, tick_ns: int, captures) -> None:
        self.sets.tick(tick_ns, captures)

    def ready(self, stamp_ns: int) -> bool:
        if self.sets.by_tick:
            return self._newest_set() is not None and self._set[1] >= stamp_ns
        return all(name in self.latest and self.latest[name][1] >= stamp_ns - self.window_ns
                   for name in STATE_SENSORS)

    def ranges(self) -> dict[str, float] | None:
        if self.sets.by_tick:
            return None if self._newest_set() is None else self._set[0]
        if not all(name in self.latest for name in STATE_SENSORS):
            return None
        return {name: self.latest[name][0] for name in STATE_SENSORS}

    def _newest_set(self):
        if self.sets.complete():
            self._set = self.sets.take()
        return self._set
