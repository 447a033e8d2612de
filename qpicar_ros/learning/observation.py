"""What a learner sees of a state: a Q-table row index, or the DQN's five-number input vector."""
import math
from collections.abc import Mapping, Sequence

import numpy as np

from qpicar_ros.discretise import state_index
from qpicar_ros.layout import SONAR_MAX_RANGE, STATE_SENSORS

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
    """The latest valid range of each state sensor, lined up with a state by its stamp (input=ranges).

    A state is stamped with the newest reading of its set; the ranges belong to it when every
    sensor has a reading no older than `window` seconds before that stamp.
    """

    def __init__(self, window: float):
        self.window = window
        self.latest: dict[str, tuple[float, float]] = {}  # name -> (range, stamp)

    def update(self, name: str, distance: float | None, stamp: float) -> None:
        """A reading of `name`; None (invalid) keeps the last valid range but counts as arrived."""
        if distance is None:
            if name not in self.latest:
                return
            distance = self.latest[name][0]
        self.latest[name] = (distance, stamp)

    def ready(self, stamp: float) -> bool:
        return all(name in self.latest and self.latest[name][1] >= stamp - self.window for name in STATE_SENSORS)

    def ranges(self) -> dict[str, float] | None:
        if not all(name in self.latest for name in STATE_SENSORS):
            return None
        return {name: self.latest[name][0] for name in STATE_SENSORS}
