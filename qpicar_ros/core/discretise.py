"""From sonar ranges to the report's learning state, and the report's crash rule (no ROS).

Levels per sensor, distance d in metres (msg_notes/facts.md):
  -1  d <= crash            (0.12)
   0  crash < d <= near     (0.20)
   1  near  < d <= far      (0.32)
   2  d > far, or +inf (REP 117: nothing within range)

Boundaries are inclusive up to BOUNDARY_TOLERANCE: sensor_msgs/Range carries
float32, in which 0.20 m is 0.2000000030 m, and 0.12 - 0.05 is 0.0699999 in
float64; a reading of exactly a threshold must land on the report's side.
"""
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from qpicar_ros.core import params
from qpicar_ros.core.layout import DIAGONAL_SENSORS, STATE_SENSORS

LEVEL_CRASH, LEVEL_NEAR, LEVEL_MID, LEVEL_FAR = -1, 0, 1, 2
N_LEVELS = 3  # non-crash levels 0, 1, 2 index the table
N_STATES = N_LEVELS ** len(STATE_SENSORS)  # 243
BOUNDARY_TOLERANCE = 1e-6  # m: far below the sonars' 1 cm resolution, far above float32 rounding


@dataclass(frozen=True)
class Thresholds:
    crash: float = params.field(0.12, "level -1 (crash) at or below this distance, m", low=0.01, high=2.55,
                                name="crash_distance")
    near: float = params.field(0.20, "level 0 at or below this distance, m", low=0.01, high=2.55,
                               name="near_distance")
    far: float = params.field(0.32, "level 1 at or below this distance, level 2 above, m", low=0.01, high=2.55,
                              name="far_distance")
    corner_margin: float = params.field(0.05, "a diagonal crashes at crash_distance minus this, m", low=0.0, high=1.0)

    def __post_init__(self):
        if not 0.0 < self.crash < self.near < self.far:
            raise ValueError(
                f"thresholds must be positive and ascending, got crash={self.crash}, near={self.near}, far={self.far}"
            )
        if not 0.0 <= self.corner_margin < self.crash:
            raise ValueError(f"corner_margin must be in [0, crash), got {self.corner_margin}")


def level(distance: float, th: Thresholds) -> int:
    """The level of one valid distance (m); -inf counts as touching, +inf as far."""
    if distance <= th.crash + BOUNDARY_TOLERANCE:
        return LEVEL_CRASH
    if distance <= th.near + BOUNDARY_TOLERANCE:
        return LEVEL_NEAR
    if distance <= th.far + BOUNDARY_TOLERANCE:
        return LEVEL_MID
    return LEVEL_FAR


def levels(ranges: Mapping[str, float], th: Thresholds) -> tuple[int, ...]:
    """The five state levels, in STATE_SENSORS order."""
    return tuple(level(ranges[name], th) for name in STATE_SENSORS)


def is_crash(ranges: Mapping[str, float], th: Thresholds) -> bool:
    """The report's crash rule: front <= crash, or a diagonal <= crash - corner_margin."""
    if ranges["front"] <= th.crash + BOUNDARY_TOLERANCE:
        return True
    diagonal_limit = th.crash - th.corner_margin + BOUNDARY_TOLERANCE
    return any(ranges[name] <= diagonal_limit for name in DIAGONAL_SENSORS)


def state_index(state_levels: Iterable[int]) -> int:
    """Index 0..242 of a state: base-3 digits, left_diag most significant.

    Level -1 on a sensor outside the crash rule (a side wall within 12 cm, a
    diagonal between 7 and 12 cm) indexes as level 0: both mean "too near".
    """
    index = 0
    for lv in state_levels:
        index = index * N_LEVELS + max(lv, LEVEL_NEAR)
    return index
