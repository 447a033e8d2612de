"""What a learner sees of a state: a Q-table row index, the DQN's five-number input vector, or the car
observation (CAR_OBSERVATION: ranges, their previous values, their ages and the last commanded actions).

The car observation is declared once here and encoded by one function (CarObservation.encode), which the agent
core (so the agent node and the headless runner) and the Gymnasium env call alike. It holds only what the real car
has: its sonars' ranges, each reading's age (the state's stamp minus the reading's capture stamp), the ranges of
the state before, and the actions it commanded itself; no simulator ground truth (pose, servo angle, speed).
"""
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from qpicar_ros.core.discretise import state_index
from qpicar_ros.core.layout import SONAR_MAX_RANGE, STATE_SENSORS

STATE_ENCODING_VERSION = 1  # bump when state_index, the level table or the input vectors change
INPUTS = ("levels", "ranges", "car")
RANGE_INPUTS = ("ranges", "car")  # inputs that need each state's own ranges (the agent subscribes the sonars)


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


@dataclass(frozen=True)
class CarObservation:
    """The `car` input, in this order (names()): per state sensor (STATE_SENSORS order) its range, then per sensor
    the previous state's range, then per sensor the reading's age, then the last `actions` commanded actions
    one-hot, newest first.

    range: min(r, range_clip) / range_clip (+inf and NaN: 1, -inf: 0), so the near field, where the car must
    turn, keeps its resolution; age: min(age, 2 * age_scale) / age_scale, age_scale one Octasonic board cycle
    (8 slots of about 60 ms). An episode's first state repeats its ranges as the previous ones and has no
    previous action (all zeros).
    """

    range_clip: float = 1.5  # m: at 0.25 m/s the car needs six seconds to reach a wall this far away
    age_scale: float = 0.5  # s
    actions: int = 2

    def names(self) -> tuple[str, ...]:
        return (*(f"range.{n}" for n in STATE_SENSORS), *(f"previous_range.{n}" for n in STATE_SENSORS),
                *(f"age.{n}" for n in STATE_SENSORS),
                *(f"action[-{k + 1}].{a}" for k in range(self.actions) for a in ("left", "forward", "right")))

    @property
    def size(self) -> int:
        return len(self.names())

    def scaled_ranges(self, ranges: Mapping[str, float]) -> np.ndarray:
        out = np.empty(len(STATE_SENSORS), dtype=np.float32)
        for i, name in enumerate(STATE_SENSORS):
            r = ranges[name]
            out[i] = 1.0 if math.isnan(r) else min(self.range_clip, max(0.0, r)) / self.range_clip
        return out

    def encode(self, ranges: Mapping[str, float], ages: Mapping[str, float], history: "ObservationHistory"
               ) -> np.ndarray:
        """The observation of a state with these ranges (m) and reading ages (s), after `history`; the history
        is not changed (ObservationHistory.push does that once the action is chosen)."""
        now = self.scaled_ranges(ranges)
        previous = now if history.previous_ranges is None else history.previous_ranges
        age = np.array([min(max(ages[n], 0.0), 2 * self.age_scale) / self.age_scale for n in STATE_SENSORS],
                       dtype=np.float32)
        actions = np.zeros(3 * self.actions, dtype=np.float32)
        for k, a in enumerate(history.actions):
            actions[3 * k + a] = 1.0
        return np.concatenate([now, previous, age, actions])


CAR_OBSERVATION = CarObservation()


class ObservationHistory:
    """What the car observation remembers within an episode: the last state's scaled ranges and the last
    actions commanded (newest first). reset() at every episode start."""

    def __init__(self, spec: CarObservation = CAR_OBSERVATION):
        self.spec = spec
        self.reset()

    def reset(self) -> None:
        self.previous_ranges: np.ndarray | None = None
        self.actions: deque[int] = deque(maxlen=self.spec.actions)

    def push(self, observation: np.ndarray, action: int) -> None:
        """After choosing `action` on `observation` (CarObservation.encode's)."""
        self.previous_ranges = observation[:len(STATE_SENSORS)].copy()
        self.actions.appendleft(action)
