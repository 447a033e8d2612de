"""The simulation's configuration (WorldConfig: every physical parameter, validated), step record, obstacles.

Kept apart from sim_bridge/world.py (the pymunk world that runs them) so the parameter schema reads on its own;
sim_bridge.world re-exports every name here.
"""
import math
from dataclasses import dataclass, field

from qpicar_ros.core import params
from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.layout import SONAR_MAX_RANGE, SONAR_MIN_RANGE
from sim_bridge.fidelity import PROFILES, FidelityProfile, FidelitySettings, fidelity_profile


@dataclass(frozen=True)
class WorldConfig:
    """Every physical parameter of the simulation (SI units, angles in rad); each a sim node parameter."""

    arena_diameter: float = params.field(1.45, "inner diameter of the circular wall (m)", low=0.5, high=20.0)
    car_length: float = params.field(0.25, "car outline length (m)", low=0.05, high=2.0)
    car_width: float = params.field(0.16, "car outline width (m)", low=0.05, high=2.0)
    # Behind the car's centre (base_link); the wheelbase is car.wheelbase.
    rear_axle_x: float = params.field(-0.07, "rear axle position ahead of the car's centre (m)", low=-1.0, high=1.0)
    car: CarModel = params.group(CarModel)
    max_speed: float = params.field(1.0, "|linear.x| is clipped to this (m/s)", low=0.01, high=10.0)
    # One action of the real car: msg_notes/sim.md.
    control_period: float = params.field(0.25, "simulated time of one step (s)", low=0.001, high=10.0)
    substeps: int = params.field(4, "minimum integration substeps per control period", low=1, high=1000)
    contact_skin: float = params.field(0.005, "the car touches a wall closer than this (m)", low=1e-4, high=0.05)
    sonar_half_angle: float = params.field(math.radians(15.0), "half the sonar beam cone (rad)", low=0.0, high=1.5)
    sonar_rays: int = params.field(5, "rays sampled across each sonar cone", low=1, high=101)
    # Before the 1 cm rounding.
    sonar_noise_std: float = params.field(0.005, "Gaussian sonar noise (m)", low=0.0, high=1.0)
    sonar_dropout: float = params.field(0.0, "probability of a NaN reading", low=0.0, high=1.0)
    sonar_min_range: float = params.field(SONAR_MIN_RANGE, "Range.min_range (m)", low=0.0, high=1.0)
    sonar_max_range: float = params.field(SONAR_MAX_RANGE, "Range.max_range (m)", low=0.1, high=20.0)
    reset_clearance: float = params.field(0.15, "least wall distance after a reset (m)", low=0.0, high=5.0)
    wall_segments: int = params.field(128, "segments of the circular wall polygon", low=16, high=4096)
    # (x, y, radius) and (x1, y1, x2, y2) in m; as parameters flat lists, grouped by grouped_obstacles.
    circle_obstacles: tuple[tuple[float, float, float], ...] = params.field(
        (), "extra pillars: flat list x, y, radius, ... (m)", array=float,
        to_field=lambda flat: grouped_obstacles("circle_obstacles", flat))
    segment_obstacles: tuple[tuple[float, float, float, float], ...] = params.field(
        (), "extra walls: flat list x1, y1, x2, y2, ... (m)", array=float,
        to_field=lambda flat: grouped_obstacles("segment_obstacles", flat))
    # How faithful to the real car (sim_bridge/fidelity.py, msg_notes/sim.md): a named profile, each of its
    # parameters changed by the sensing_* / actuation_* parameters ([] keeps the profile's value).
    profile: str = params.field("car", "fidelity profile: car (the real car's sensing and actuation) or ideal "
                                "(simultaneous exact sonars, instant actuation)", choices=tuple(PROFILES))
    fidelity_settings: FidelitySettings = params.group(FidelitySettings)
    # Not a node parameter: the resolved profile. Left None it is `profile` with `fidelity_settings` applied; a
    # FidelityProfile given in code (tests, calibration) wins over both.
    fidelity: FidelityProfile | None = params.in_code(lambda: None)

    def __post_init__(self):
        if self.fidelity is None:
            object.__setattr__(self, "fidelity", self.fidelity_settings.apply(fidelity_profile(self.profile)))
        checks = {
            "arena_diameter": self.arena_diameter > 0,
            "car_length": self.car_length > 0,
            "car_width": self.car_width > 0,
            "max_speed": self.max_speed > 0,
            "control_period": self.control_period > 0,
            "substeps": self.substeps >= 1,
            "contact_skin": self.contact_skin > 0,
            "sonar_half_angle": 0 <= self.sonar_half_angle < math.pi / 2,
            "sonar_rays": self.sonar_rays >= 1,
            "sonar_noise_std": self.sonar_noise_std >= 0,
            "sonar_dropout": 0 <= self.sonar_dropout <= 1,
            "sonar_min_range": 0 <= self.sonar_min_range < self.sonar_max_range,
            "reset_clearance": self.reset_clearance >= 0,
            "wall_segments": self.wall_segments >= 16,
            "arena fits the car": self.car_radius + self.reset_clearance < self.arena_radius,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"invalid WorldConfig: {', '.join(bad)} ({self})")

    @property
    def arena_radius(self) -> float:
        return self.arena_diameter / 2.0

    @property
    def car_radius(self) -> float:
        """Radius of the circle around the car's centre that holds its outline."""
        return math.hypot(self.car_length / 2.0, self.car_width / 2.0)


OBSTACLE_WIDTHS = {"circle_obstacles": 3, "segment_obstacles": 4}  # numbers per obstacle


def grouped_obstacles(name: str, flat) -> tuple[tuple[float, ...], ...]:
    """A flat parameter list (x, y, r, x, y, r, ... or x1, y1, x2, y2, ...) as WorldConfig's tuple of obstacles."""
    flat, width = [float(v) for v in flat], OBSTACLE_WIDTHS[name]
    if len(flat) % width:
        raise ValueError(f"{name} needs groups of {width} numbers, got {len(flat)}")
    # A NaN or negative size makes every sonar read -inf with the car nowhere near it: refuse the parameter.
    for i, value in enumerate(flat):
        if not math.isfinite(value):
            raise ValueError(f"{name}[{i}] = {value}: obstacle coordinates and sizes must be finite")
    if name == "circle_obstacles":
        for i in range(2, len(flat), width):
            if flat[i] <= 0.0:
                raise ValueError(f"{name}[{i}] = {flat[i]}: an obstacle's radius must be positive (m)")
    return tuple(tuple(flat[i:i + width]) for i in range(0, len(flat), width))


@dataclass(frozen=True)
class StepResult:
    time: float  # s, simulated
    readings: dict[str, float]  # sonar name -> Range.range (m, REP 117), exactly what the sim node publishes
    contact: bool  # the car touches a wall or obstacle (ground truth)
    pose: tuple[float, float, float]  # x, y (m, arena centre = origin), yaw (rad)
    twist: tuple[float, float]  # linear.x (m/s), angular.z (rad/s) the car actually moved with (0, 0 when blocked)
    # sonar name -> simulated time (s) the reading was captured (the ping of its board slot); `time` when ideal
    capture_times: dict[str, float] = field(default_factory=dict)
