"""How faithful the simulated car is to the real one: sensing and actuation effects, profiles, randomisation (no ROS).

    WorldConfig(profile="ideal")             # a named profile (PROFILES); the default is "car"
    WorldConfig(fidelity=PROFILES["car"])     # or a FidelityProfile object; it wins over `profile`

A profile is a SensingFidelity plus an ActuationFidelity. Every numeric parameter is either a value or a
(low, high) range sampled uniformly once per episode (World construction and every World.reset()) from the
World's seeded generator, so one seed reproduces a randomised run exactly. The `ideal` profile switches every
effect off and the World then runs its original code path untouched (bit-identical to the pre-fidelity World:
test/test_fidelity.py). Reasons for the `car` defaults: msg_notes/sim.md, "Fidelity profiles".

Sensing (the Octasonic board, andygrove/octasonic-firmware): the board pings its channels in turn, one slot of
`ping_period` each (echo wait plus its 50 ms pause), and keeps the latest reading of each; the driver reads them
whenever it likes. So each reading has its own capture time, the start of its channel's latest finished slot,
and is the range seen from the car's pose at that time. A surface hit at an incidence beyond `grazing_angle`
sends no echo back (the ray reports the next surface or nothing), a ping may catch another sonar's echo (a
spurious short reading) or get no echo line at all (the firmware's 0: NaN), and the firmware truncates the echo
time to integer centimetres (count / 58). A `delay` (0 on both profiles; the stress set's sonar_delay,
sim_bridge/stress.py) hands the car each reading that much later: what the board held `delay` ago.

Actuation: the steering servo turns at most `servo_slew_rate`; the wheels turn `max_wheel_angle` at the servo's
full lock (the linkage); the motor speed follows the PWM duty the driver would send (hardware/drive.py) through
a dead band and a per-episode battery factor, with a first-order lag; the yaw rate is scaled (slip) and gets
white noise per control period.
"""
import dataclasses
import math
from dataclasses import dataclass, field, fields
from functools import cached_property

import numpy as np

from qpicar_ros.core import params
from sim_bridge.fidelity_models import Board, Drivetrain, PoseHistory, measure_ping

# The per-step models (fidelity_models.py) are re-exported so `from sim_bridge.fidelity import Board` holds.
__all__ = [
    "CAR", "PROFILES", "ActuationFidelity", "Board", "Drivetrain", "FidelityProfile", "FidelitySettings",
    "PARAMETER_DESCRIPTIONS", "PoseHistory", "SensingFidelity", "fidelity_profile", "measure_ping",
]

Param = float | tuple[float, float]  # a value, or (low, high): sampled uniformly once per episode


def _copy(obj):
    """A shallow copy of a frozen dataclass without running its __init__ (fast: World.reset() samples often)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    return new


def _check(name: str, value: Param, ok) -> list[str]:
    values = value if isinstance(value, tuple) else (value,)
    if isinstance(value, tuple) and (len(value) != 2 or value[0] > value[1]):
        return [f"{name} range must be (low, high) with low <= high"]
    return [] if all(ok(float(v)) for v in values) else [name]


@dataclass(frozen=True)
class SensingFidelity:
    ping_period: Param = 0.0  # s per board slot (one channel's ping); 0: every sonar reads at the step's instant
    board_channels: int = 8  # slots per board cycle: the board pings sensor_count channels, 8 on the car
    grazing_angle: Param = math.pi / 2  # rad; a surface hit at a larger incidence (from its normal) gives no echo
    crosstalk_probability: Param = 0.0  # per ping: a spurious short echo instead of the true range
    crosstalk_max_range: Param = 0.30  # m; a spurious echo reads uniformly in [sonar_min_range, this]
    dropout: Param = 0.0  # per ping: no echo line (firmware 0, NaN); on top of WorldConfig.sonar_dropout
    integer_cm: bool = False  # truncate to whole centimetres like the firmware (False: round, the ideal World's)
    # s from the end of a reading's slot until the car has it (a stress perturbation: msg_notes/sim.md "Stress set");
    # the reading delivered at time t is the board's reading held at t - delay, its capture time kept
    delay: Param = 0.0

    def problems(self) -> list[str]:
        return (_check("ping_period", self.ping_period, lambda v: 0.0 <= v <= 1.0)
                + ([] if 1 <= self.board_channels <= 8 else ["board_channels"])
                + _check("grazing_angle", self.grazing_angle, lambda v: 0.0 < v <= math.pi / 2)
                + _check("crosstalk_probability", self.crosstalk_probability, lambda v: 0.0 <= v <= 1.0)
                + _check("crosstalk_max_range", self.crosstalk_max_range, lambda v: v > 0.0)
                + _check("dropout", self.dropout, lambda v: 0.0 <= v <= 1.0)
                + _check("delay", self.delay, lambda v: 0.0 <= v <= 5.0))

    @cached_property
    def is_ideal(self) -> bool:
        return self == SensingFidelity()


@dataclass(frozen=True)
class ActuationFidelity:
    servo_slew_rate: Param = math.inf  # rad/s the steering servo turns at most
    max_wheel_angle: Param | None = None  # rad the wheels turn at the servo's full lock; None: the servo's angle
    motor_time_constant: Param = 0.0  # s, first-order lag of the speed; 0: instant
    forward_duty: float = 0.65  # PWM duty of CarModel.forward_speed (the driver's speed_scale, the report's 65 %)
    deadband_duty: Param = 0.0  # PWM duty below which the motor does not turn
    battery: Param = 1.0  # speed at forward_duty / CarModel.forward_speed (charge, motor spread)
    yaw_rate_scale: Param = 1.0  # actual / kinematic yaw rate (slip; < 1 understeer)
    yaw_rate_noise_std: Param = 0.0  # rad/s, Gaussian, drawn once per control period
    substeps: int = 1  # integration steps per control period for the slew and the lag

    def problems(self) -> list[str]:
        wheel = [] if self.max_wheel_angle is None else _check(
            "max_wheel_angle", self.max_wheel_angle, lambda v: 0.0 < v < math.pi / 2)
        return (_check("servo_slew_rate", self.servo_slew_rate, lambda v: v > 0.0) + wheel
                + _check("motor_time_constant", self.motor_time_constant, lambda v: 0.0 <= v <= 10.0)
                + ([] if 0.0 < self.forward_duty <= 1.0 else ["forward_duty"])
                + _check("deadband_duty", self.deadband_duty, lambda v: 0.0 <= v < self.forward_duty)
                + _check("battery", self.battery, lambda v: v > 0.0)
                + _check("yaw_rate_scale", self.yaw_rate_scale, lambda v: v > 0.0)
                + _check("yaw_rate_noise_std", self.yaw_rate_noise_std, lambda v: v >= 0.0)
                + ([] if self.substeps >= 1 else ["substeps"]))

    @cached_property
    def is_ideal(self) -> bool:
        return self == ActuationFidelity()


@dataclass(frozen=True)
class FidelityProfile:
    sensing: SensingFidelity = field(default_factory=SensingFidelity)
    actuation: ActuationFidelity = field(default_factory=ActuationFidelity)

    def __post_init__(self):
        bad = self.sensing.problems() + self.actuation.problems()
        if bad:
            raise ValueError(f"invalid FidelityProfile: {', '.join(bad)}")

    @cached_property
    def is_ideal(self) -> bool:
        return self.sensing.is_ideal and self.actuation.is_ideal

    @cached_property
    def _ranges(self) -> tuple[tuple[str, str, float, float], ...]:
        """(part, field, low, high) of every range, in field order."""
        return tuple((part, f.name, *getattr(getattr(self, part), f.name)) for part in ("sensing", "actuation")
                     for f in fields(getattr(self, part)) if isinstance(getattr(getattr(self, part), f.name), tuple))

    def sampled(self, rng: np.random.Generator) -> "FidelityProfile":
        """This profile with every range replaced by one uniform draw (one call, in field order: a seed reproduces
        it); a profile without ranges draws nothing. Copies, not constructors: World.reset() calls this often."""
        if not self._ranges:
            return self
        draws = rng.random(len(self._ranges)).tolist()
        parts = {"sensing": _copy(self.sensing), "actuation": _copy(self.actuation)}
        for (part, name, low, high), u in zip(self._ranges, draws, strict=True):
            object.__setattr__(parts[part], name, low + u * (high - low))  # the copy is ours: frozen for others
        profile = _copy(self)
        profile.__dict__.pop("_ranges", None)  # is_ideal stays: a profile with ranges is never ideal
        object.__setattr__(profile, "sensing", parts["sensing"])
        object.__setattr__(profile, "actuation", parts["actuation"])
        return profile


# The real car as far as the report, its code, the firmware and the kit tell (msg_notes/sim.md gives the reasons);
# the calibration (sim_bridge/calibration.py) against crash_log_dqn_relu.txt chose the tuned values.
CAR = FidelityProfile(
    SensingFidelity(
        ping_period=(0.055, 0.065),
        board_channels=8,
        grazing_angle=(math.radians(35.0), math.radians(45.0)),
        crosstalk_probability=0.0005,
        crosstalk_max_range=0.30,
        dropout=0.02,
        integer_cm=True,
    ),
    ActuationFidelity(
        servo_slew_rate=math.radians(60.0) / 0.2,
        max_wheel_angle=(math.radians(22.0), math.radians(28.0)),
        motor_time_constant=0.15,
        deadband_duty=0.2,
        battery=(0.85, 1.05),
        yaw_rate_scale=(0.85, 1.0),
        yaw_rate_noise_std=0.15,
        substeps=1,  # the servo's and the motor's means over the period are exact; the poses in between linear
    ),
)
PROFILES = {"ideal": FidelityProfile(), "car": CAR}


def fidelity_profile(name: str) -> FidelityProfile:
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown fidelity profile {name!r}; known: {', '.join(PROFILES)}") from None


# -- as node parameters ----------------------------------------------------------------------------------------
# Every field of SensingFidelity / ActuationFidelity is a sim node parameter `sensing_<field>` / `actuation_<field>`
# (SI units: s, rad, m, rad/s). [] (the default) keeps the profile's value; a number (or true/false) sets it; a
# [low, high] list makes it a range sampled once per episode (the fields typed Param). [] and not "": a ROS params
# file's [] declares the parameter unset, which a later params file may still set to a number or a list.
# msg_notes/sim.md, "Profile files".
PARAMETER_DESCRIPTIONS = {
    "sensing": {
        "ping_period": "s per Octasonic board slot (one channel's ping); 0: every sonar reads at the step's instant",
        "board_channels": "slots per board cycle (the board pings this many channels in turn)",
        "grazing_angle": "rad; a surface hit at a larger incidence (from its normal) sends no echo",
        "crosstalk_probability": "per ping: a spurious short echo instead of the true range",
        "crosstalk_max_range": "m; a spurious echo reads uniformly in [sonar_min_range, this]",
        "dropout": "per ping: no echo line (NaN); on top of sonar_dropout",
        "integer_cm": "truncate to whole centimetres like the firmware (false: round to 1 cm)",
        "delay": "s a reading reaches the car later: at time t it gets the reading the board held at t - delay "
                 "(capture times kept); 0: at once",
    },
    "actuation": {
        "servo_slew_rate": "rad/s the steering servo turns at most",
        "max_wheel_angle": "rad the wheels turn at the servo's full lock (the linkage)",
        "motor_time_constant": "s, first-order lag of the speed; 0: instant",
        "forward_duty": "PWM duty of forward_speed (the driver's speed scale)",
        "deadband_duty": "PWM duty below which the motor does not turn",
        "battery": "speed at forward_duty / forward_speed (charge, motor spread)",
        "yaw_rate_scale": "actual / kinematic yaw rate (slip; < 1 understeer)",
        "yaw_rate_noise_std": "rad/s, Gaussian yaw-rate noise drawn once per control period",
        "substeps": "integration steps per control period for the servo slew and the motor lag",
    },
}
_PARTS = {"sensing": SensingFidelity, "actuation": ActuationFidelity}


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _unset(value) -> bool:
    return value is None or (isinstance(value, list | tuple) and len(value) == 0)  # a ROS node gets None for []


def _accepts(kind: str):
    """The check of one fidelity parameter: [] (the profile's), a value of its kind, or for `range` a [low, high]."""
    def check(value) -> str | None:
        if _unset(value):
            return None
        if kind == "bool":
            return None if isinstance(value, bool) else "expected true, false or [] (the profile's)"
        if kind == "int":
            return None if isinstance(value, int) and not isinstance(value, bool) else \
                "expected an integer or [] (the profile's)"
        if _is_number(value):
            return None
        if kind == "range" and isinstance(value, list | tuple) and len(value) == 2 and all(map(_is_number, value)):
            return None if value[0] <= value[1] else "a range must be [low, high] with low <= high"
        return "expected a number" + (", a [low, high] list" if kind == "range" else "") + " or [] (the profile's)"
    return check


def _setting(value):
    """A parameter value as the settings field: () for the profile's, (low, high) for a range, else the value."""
    if _unset(value):
        return ()
    return (float(value[0]), float(value[1])) if isinstance(value, list | tuple) else value


def _kind(cls, name: str) -> str:
    default = getattr(cls(), name)
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    return "float" if name == "forward_duty" else "range"


def _settings_fields():
    out = []
    for part, cls in _PARTS.items():
        for f in fields(cls):
            kind = _kind(cls, f.name)
            ranged = "; [low, high]: sampled per episode" if kind == "range" else ""
            desc = PARAMETER_DESCRIPTIONS[part][f.name] + ranged
            out.append((f"{part}_{f.name}", Param | bool | int | tuple,
                        params.field((), desc + "; []: the profile's", accepts=_accepts(kind), to_field=_setting)))
    return out


def _apply(self, profile: FidelityProfile) -> FidelityProfile:
    """`profile` with every parameter that is not () replaced."""
    parts = {}
    for part, cls in _PARTS.items():
        changes = {}
        for f in fields(cls):
            value = getattr(self, f"{part}_{f.name}")
            if value == ():
                continue
            changes[f.name] = float(value) if _kind(cls, f.name) in ("range", "float") and not isinstance(
                value, tuple) else value
        parts[part] = dataclasses.replace(getattr(profile, part), **changes) if changes else getattr(profile, part)
    return FidelityProfile(**parts) if any(p is not getattr(profile, k) for k, p in parts.items()) else profile


# The fidelity parameters of the sim node (a params.group of WorldConfig); apply(profile) -> the FidelityProfile.
FidelitySettings = dataclasses.make_dataclass("FidelitySettings", _settings_fields(), frozen=True,
                                              namespace={"apply": _apply, "__module__": __name__})
