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
import typing
from dataclasses import dataclass, field, fields
from functools import cached_property

import numpy as np

from qpicar_ros.core import params
from sim_bridge.fidelity_models import Board, Drivetrain, PoseHistory, measure_ping

# The per-step models (fidelity_models.py) are re-exported so `from sim_bridge.fidelity import Board` holds.
__all__ = [
    "CAR", "PROFILES", "ActuationFidelity", "Board", "Drivetrain", "FidelityProfile", "FidelitySettings",
    "PoseHistory", "SensingFidelity", "fidelity_profile", "measure_ping",
]

Param = float | tuple[float, float]  # a value, or (low, high): sampled uniformly once per episode


def _copy(obj):
    """A shallow copy of a frozen dataclass without running its __init__ (fast: World.reset() samples often)."""
    new = object.__new__(type(obj))
    new.__dict__.update(obj.__dict__)
    return new


@dataclass(frozen=True)
class Interval:
    """The values a fidelity parameter may take (each end of a [low, high] range too); `high` may name a field."""

    low: float | None = None
    high: float | str | None = None
    low_open: bool = False
    high_open: bool = False

    def holds(self, v: float, part) -> bool:
        high = getattr(part, self.high) if isinstance(self.high, str) else self.high
        # Written so that NaN fails: every numeric parameter has a low end.
        return ((self.low is None or (v > self.low if self.low_open else v >= self.low))
                and (high is None or (v < high if self.high_open else v <= high)))

    def __str__(self) -> str:
        low = "" if self.low is None else f"{_number(self.low)} {'<' if self.low_open else '<='} "
        high = "" if self.high is None else f" {'<' if self.high_open else '<='} {_number(self.high)}"
        return f"{low}v{high}"


def _number(value) -> str:
    return value if isinstance(value, str) else f"{value:.4g}"


_META = "qpicar_fidelity"


def _fidelity_field(default, unit: str, doc: str, allowed: Interval | None = None):
    """A SensingFidelity / ActuationFidelity field: its default (the ideal profile's), unit ("" for a pure number),
    doc and allowed values; the node parameter sensing_<field> / actuation_<field> is declared from it."""
    return field(default=default, metadata={_META: {"unit": unit, "doc": doc, "allowed": allowed}})


def _meta(f) -> dict:
    return f.metadata[_META]


def _is_ranged(f) -> bool:
    """A field typed Param: a value or a (low, high) range sampled per episode."""
    return tuple[float, float] in typing.get_args(f.type)


def _problems(part) -> list[str]:
    """The fields of `part` whose value (or either end of its range) is not allowed; a bad range is named so."""
    bad = []
    for f in fields(part):
        value, allowed = getattr(part, f.name), _meta(f)["allowed"]
        if allowed is None or value is None:  # no limits (a bool), or None where the type allows it
            continue
        if isinstance(value, tuple) and (len(value) != 2 or value[0] > value[1]):
            bad.append(f"{f.name} range must be (low, high) with low <= high")
        elif not all(allowed.holds(float(v), part) for v in (value if isinstance(value, tuple) else (value,))):
            bad.append(f.name)
    return bad


_PROBABILITY, _POSITIVE = Interval(0.0, 1.0), Interval(0.0, low_open=True)


@dataclass(frozen=True)
class SensingFidelity:
    ping_period: Param = _fidelity_field(
        0.0, "s", "per Octasonic board slot (one channel's ping); 0: every sonar reads at the step's instant",
        Interval(0.0, 1.0))
    board_channels: int = _fidelity_field(
        8, "", "slots per board cycle (the board pings this many channels, its sensor_count, in turn)",
        Interval(1, 8))
    grazing_angle: Param = _fidelity_field(
        math.pi / 2, "rad", "a surface hit at a larger incidence (from its normal) sends no echo",
        Interval(0.0, math.pi / 2, low_open=True))
    crosstalk_probability: Param = _fidelity_field(
        0.0, "", "per ping: a spurious short echo instead of the true range", _PROBABILITY)
    crosstalk_max_range: Param = _fidelity_field(
        0.30, "m", "a spurious echo reads uniformly in [sonar_min_range, this]", _POSITIVE)
    dropout: Param = _fidelity_field(
        0.0, "", "per ping: no echo line (the firmware's 0: NaN); on top of sonar_dropout", _PROBABILITY)
    integer_cm: bool = _fidelity_field(
        False, "", "truncate to whole centimetres like the firmware (false: round to 1 cm, the ideal World's)")
    # A stress perturbation (msg_notes/sim.md "Stress set"), not an effect of the real car.
    delay: Param = _fidelity_field(
        0.0, "s", "a reading reaches the car this much later: at time t it gets the reading the board held at "
        "t - delay (capture times kept); 0: at once", Interval(0.0, 5.0))

    def problems(self) -> list[str]:
        return _problems(self)

    @cached_property
    def is_ideal(self) -> bool:
        return self == SensingFidelity()


@dataclass(frozen=True)
class ActuationFidelity:
    servo_slew_rate: Param = _fidelity_field(math.inf, "rad/s", "the steering servo turns at most this fast", _POSITIVE)
    max_wheel_angle: Param | None = _fidelity_field(
        None, "rad", "the wheels turn this far at the servo's full lock (the linkage; ideal: the servo's angle)",
        Interval(0.0, math.pi / 2, low_open=True, high_open=True))
    motor_time_constant: Param = _fidelity_field(
        0.0, "s", "first-order lag of the speed; 0: instant", Interval(0.0, 10.0))
    # The driver's speed_scale (hardware/drive.py), the report's 65 %; a value only, never a range.
    forward_duty: float = _fidelity_field(
        0.65, "", "PWM duty of forward_speed (the driver's speed scale)", Interval(0.0, 1.0, low_open=True))
    deadband_duty: Param = _fidelity_field(
        0.0, "", "PWM duty below which the motor does not turn", Interval(0.0, "forward_duty", high_open=True))
    battery: Param = _fidelity_field(
        1.0, "", "speed at forward_duty / forward_speed (charge, motor spread)", _POSITIVE)
    yaw_rate_scale: Param = _fidelity_field(
        1.0, "", "actual / kinematic yaw rate (slip; < 1 understeer)", _POSITIVE)
    yaw_rate_noise_std: Param = _fidelity_field(
        0.0, "rad/s", "Gaussian yaw-rate noise, drawn once per control period", Interval(0.0))
    substeps: int = _fidelity_field(
        1, "", "integration steps per control period for the servo slew and the motor lag", Interval(1))

    def problems(self) -> list[str]:
        return _problems(self)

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
# Every field of SensingFidelity / ActuationFidelity is a sim node parameter `sensing_<field>` / `actuation_<field>`,
# declared from the field (its unit, doc and allowed values). [] (the default) keeps the profile's value; a number
# (or true/false) sets it; a [low, high] list makes it a range sampled once per episode (the fields typed Param).
# [] and not "": a ROS params file's [] declares the parameter unset, which a later params file may still set to a
# number or a list. msg_notes/sim.md, "Profile files".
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


def _kind(f) -> str:
    if _is_ranged(f):
        return "range"
    return {bool: "bool", int: "int", float: "float"}[f.type]


def parameter_description(f) -> str:
    """What `ros2 param describe` says of the node parameter of fidelity field `f`."""
    meta = _meta(f)
    bounds = ", ".join(str(x) for x in (meta["unit"], meta["allowed"]) if x)
    allowed = f" ({bounds})" if bounds else ""
    ranged = "; [low, high]: sampled per episode" if _is_ranged(f) else ""
    return f"{meta['doc']}{allowed}{ranged}; []: the profile's"


def _settings_fields():
    return [(f"{part}_{f.name}", Param | bool | int | tuple,
             params.field((), parameter_description(f), accepts=_accepts(_kind(f)), to_field=_setting))
            for part, cls in _PARTS.items() for f in fields(cls)]


def _apply(self, profile: FidelityProfile) -> FidelityProfile:
    """`profile` with every parameter that is not () replaced."""
    parts = {}
    for part, cls in _PARTS.items():
        changes = {}
        for f in fields(cls):
            value = getattr(self, f"{part}_{f.name}")
            if value == ():
                continue
            changes[f.name] = float(value) if _kind(f) in ("range", "float") and not isinstance(value, tuple) \
                else value
        parts[part] = dataclasses.replace(getattr(profile, part), **changes) if changes else getattr(profile, part)
    return FidelityProfile(**parts) if any(p is not getattr(profile, k) for k, p in parts.items()) else profile


# The fidelity parameters of the sim node (a params.group of WorldConfig); apply(profile) -> the FidelityProfile.
FidelitySettings = dataclasses.make_dataclass("FidelitySettings", _settings_fields(), frozen=True,
                                              namespace={"apply": _apply, "__module__": __name__})
