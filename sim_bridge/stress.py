"""The stress set: held-out perturbations of the `car` profile beyond its randomisation range (issue #20; no ROS).

    from sim_bridge import stress
    stress.names()                          # ("sonar_delay", "spurious_echoes", ...)
    HeadlessRun({"sim": {**stress.overrides("motor_lag")["sim"], "seed": 1}, ...})

Each case is a set of sim node parameters on top of config/sim.yaml (the `{"sim": {...}}` form HeadlessRun, the
graphs and `qpicar launch` take), for evaluating a driving policy on conditions it was not trained on. A value that
scales a car-profile value is computed from `fidelity.CAR` here, not retyped, so a recalibrated profile moves the
stress set with it. What each case changes and its values: msg_notes/sim.md, "Stress set".
"""
import copy
import math
from dataclasses import dataclass, field

from sim_bridge.fidelity import CAR
from sim_bridge.world_config import WorldConfig


@dataclass(frozen=True)
class StressCase:
    doc: str  # one line: what the case changes
    sim: dict = field(default_factory=dict)  # sim node parameters (flat lists for obstacles and ranges)

    def overrides(self) -> dict[str, dict]:
        return {"sim": copy.deepcopy(self.sim)}  # the lists too: a caller may change its copy


def _scaled(value, factor: float):
    """A car-profile value (a number or a (low, high) range) times factor, as a node parameter value."""
    if isinstance(value, tuple):
        return [value[0] * factor, value[1] * factor]
    return value * factor


# -- the room: a rounded square with two pillars, inside the default arena -------------------------------------
ARENA_RADIUS = WorldConfig().arena_radius  # 0.725 m, the default arena the room is built into
ROOM_HALF_WIDTH = 0.65  # m, centre to each of the four straight walls: a 1.3 m square, the arena's arc at each corner
ROOM_PILLARS = ((0.05, 0.04, 0.07), (-0.45, 0.45, 0.05))  # x, y, radius (m): one near the centre, one in a corner


def room_walls(half_width: float = ROOM_HALF_WIDTH, radius: float = ARENA_RADIUS) -> tuple[tuple[float, ...], ...]:
    """The four straight walls x = +-half_width, y = +-half_width as chords of the arena circle, each running 5 mm
    past the circle so no gap is left between a wall's end and the arena's wall polygon."""
    end = math.sqrt((radius + 0.005) ** 2 - half_width ** 2)
    h = half_width
    return ((h, -end, h, end), (-h, -end, -h, end), (-end, h, end, h), (-end, -h, end, -h))


def _flat(groups) -> list[float]:
    return [float(v) for g in groups for v in g]


STRESS_CASES: dict[str, StressCase] = {
    "sonar_delay": StressCase(
        "every sonar reading reaches the car 0.25 s later (each reading's age +0.25 s; capture stamps stay true)",
        {"profile": "car", "sensing_delay": CAR.sensing.delay + 0.25}),
    "spurious_echoes": StressCase(
        "1 % of pings give a spurious short echo (the cross-talk model: uniform in [sonar_min_range, "
        "crosstalk_max_range]; the car's 0.05 % raised to 1 %)",
        {"profile": "car", "sensing_crosstalk_probability": 0.01}),
    "servo_slew": StressCase(
        "the steering servo takes 1.5x as long lock to lock (slew rate / 1.5)",
        {"profile": "car", "actuation_servo_slew_rate": _scaled(CAR.actuation.servo_slew_rate, 1.0 / 1.5)}),
    "wheel_angle": StressCase(
        "the wheels turn 20 % less at full lock (the car's max wheel angle range x 0.8)",
        {"profile": "car", "actuation_max_wheel_angle": _scaled(CAR.actuation.max_wheel_angle, 0.8)}),
    "motor_lag": StressCase(
        "the motor's first-order lag twice as long (time constant x 2)",
        {"profile": "car", "actuation_motor_time_constant": _scaled(CAR.actuation.motor_time_constant, 2.0)}),
    "room": StressCase(
        f"a rounded-square room ({2 * ROOM_HALF_WIDTH:g} m between opposite walls, the arena's arc at the corners) "
        "with two pillars, instead of the empty circle",
        {"profile": "car", "segment_obstacles": _flat(room_walls()), "circle_obstacles": _flat(ROOM_PILLARS)}),
}


def names() -> tuple[str, ...]:
    return tuple(STRESS_CASES)


def overrides(name: str) -> dict[str, dict]:
    """The case's parameter overrides, {"sim": {...}}: a fresh dict each call (merge seeds etc. into it freely)."""
    try:
        return STRESS_CASES[name].overrides()
    except KeyError:
        raise ValueError(f"unknown stress case {name!r}; known: {', '.join(STRESS_CASES)}") from None
