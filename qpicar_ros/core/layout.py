"""The car's sensor layout and the graph's topic names: one place for both.

Mount angles follow REP 103 (x forward, y left, angles counter-clockwise).
"""
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Sonar:
    name: str
    angle: float  # mount direction in the car frame, rad
    channel: int  # Octasonic channel on the real car (msg_notes/facts.md)

    @property
    def topic(self) -> str:
        return f"sonar/{self.name}"

    @property
    def frame_id(self) -> str:
        return f"sonar_{self.name}_link"


SONARS = (
    Sonar("left_diag", math.radians(45.0), 0),
    Sonar("front", 0.0, 1),
    Sonar("right_diag", math.radians(-45.0), 2),
    Sonar("left", math.radians(90.0), 5),
    Sonar("right", math.radians(-90.0), 4),
    Sonar("rear", math.radians(180.0), 3),
)
SONAR_BY_NAME = {s.name: s for s in SONARS}
SONAR_NAMES = tuple(s.name for s in SONARS)

# The five learning-state sensors in the report's order; the rear sonar only
# guards the recovery reverse.
STATE_SENSORS = ("left_diag", "front", "right_diag", "left", "right")
FRONT_SENSORS = ("left_diag", "front", "right_diag")
SIDE_SENSORS = ("left", "right")
DIAGONAL_SENSORS = ("left_diag", "right_diag")
# The sonars the crash recovery ticks on: the crash rule's front and diagonals, the rear guarding the reverse.
RECOVERY_SENSORS = ("front", *DIAGONAL_SENSORS, "rear")

# Octasonic limits: integer centimetres, 2..255 cm.
SONAR_MIN_RANGE = 0.02
SONAR_MAX_RANGE = 2.55

# Relative topic names, so a namespace moves the whole car.
CMD_VEL_TOPIC = "cmd_vel"
SONAR_SET_TOPIC = "sonar/set"  # per tick: the tick stamp and each sonar's capture stamp (msg_notes/topics.md)
STATE_TOPIC = "state"
CRASH_TOPIC = "crash"
RECOVERY_ACTIVE_TOPIC = "recovery/active"
RECOVERY_END_TOPIC = "recovery/end"
PROGRESS_TOPIC = "agent/progress"
ODOM_TOPIC = "sim/odom"
CONTACT_TOPIC = "sim/contact"

# Actions of the report: 0 turn left, 1 forward, 2 turn right.
ACTION_LEFT, ACTION_FORWARD, ACTION_RIGHT = 0, 1, 2
ACTION_NAMES = ("left", "forward", "right")
