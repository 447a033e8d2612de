"""Encoding of the project's records (qpicar_ros/core/message_records.py) in standard messages (msg_notes/topics.md).

Without a custom interface package (it cannot be built on the pip route), the
state, crash and progress records travel as std_msgs multi-arrays whose one
dimension's label names the fields in order. Decoding checks that label, so
a publisher of another layout is refused instead of misread.
"""
import math
from array import array
from collections.abc import Mapping
from dataclasses import astuple, fields

from std_msgs.msg import Float64MultiArray, Int32MultiArray, MultiArrayDimension

# The records themselves live in qpicar_ros.core.message_records (no ROS); re-exported for callers of messages.
from qpicar_ros.core.layout import SONAR_NAMES, STATE_SENSORS
from qpicar_ros.core.message_records import CrashEvent, Progress, RecoveryEnd, SonarSetStamps, StateRecord

__all__ = ["CrashEvent", "Progress", "RecoveryEnd", "SonarSetStamps", "StateRecord", "SonarSetEncoder",
           "decode_record", "decode_sonar_set", "decode_state", "decode_state_readings", "encode_record",
           "encode_state", "stamp_ns"]


def stamp_ns(msg) -> int:
    """The header stamp of a stamped message in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


STATE_LABEL = ",".join((*STATE_SENSORS, "crash", "stamp_sec", "stamp_nanosec"))
# With the discretiser's readings_in_state (the sim graph), the state carries its set's readings of the state
# sensors too, as its sonar/set brought them: the sonars' min_range and max_range, then each sensor's capture stamp
# (-1, -1: no reading in the set) and range; the floats (float32 in Range, so exact) as the int32 of their float32
# bits (numpy: np.int32(v).view(np.float32)). An input=car agent then needs no message but the state (its
# readings_from_state). The state's stamp is the set's tick.
STATE_READINGS_LABEL = ",".join((STATE_LABEL, "min_range_f32", "max_range_f32",
                                 *(f"{n}_{part}" for n in STATE_SENSORS for part in ("capture_sec", "capture_nanosec",
                                                                                     "range_f32"))))
_NO_CAPTURE = (-1, -1)


def encode_state(record: StateRecord, sonar_set: SonarSetStamps | None = None) -> Int32MultiArray:
    """The state record; with `sonar_set` (a set carrying readings, whose tick is the record's stamp) the
    STATE_READINGS_LABEL layout."""
    msg = Int32MultiArray()
    values = [*record.levels, int(record.crash), record.stamp_sec, record.stamp_nanosec]
    label = STATE_LABEL
    if sonar_set is not None:
        label = STATE_READINGS_LABEL
        captures = sonar_set.captures
        floats = array("f", [*sonar_set.range_limits, *(sonar_set.readings[n] if captures.get(n) is not None
                                                       else math.nan for n in STATE_SENSORS)])
        low, high, *ranges = array("i", floats.tobytes())
        values += [low, high]
        for name, bits in zip(STATE_SENSORS, ranges, strict=True):
            c = captures.get(name)
            values += [*(_NO_CAPTURE if c is None else divmod(c, 1_000_000_000)), bits]
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    msg.data = values
    return msg


def decode_state(msg: Int32MultiArray) -> StateRecord:
    """The state record of either layout; ValueError for another layout or levels out of -1..2."""
    with_readings = bool(msg.layout.dim) and msg.layout.dim[0].label == STATE_READINGS_LABEL
    _check_layout(msg, STATE_READINGS_LABEL if with_readings else STATE_LABEL)
    d = msg.data
    n = len(STATE_SENSORS)
    if any(lv not in (-1, 0, 1, 2) for lv in d[:n]):
        raise ValueError(f"state levels must be -1..2, got {list(d[:n])}")
    return StateRecord(tuple(d[:n]), bool(d[n]), d[n + 1], d[n + 2])


def decode_state_readings(msg: Int32MultiArray) -> tuple[StateRecord, SonarSetStamps | None]:
    """The state record and, in the STATE_READINGS_LABEL layout, its set's readings of the state sensors (a
    SonarSetStamps of the state's tick; None in the plain layout); ValueError for another layout."""
    record = decode_state(msg)
    if msg.layout.dim[0].label != STATE_READINGS_LABEL:
        return record, None
    rest = list(msg.data[len(STATE_SENSORS) + 3:])
    per_sensor = [rest[2 + 3 * i:5 + 3 * i] for i in range(len(STATE_SENSORS))]
    low, high, *ranges = array("f", array("i", [rest[0], rest[1], *(s[2] for s in per_sensor)]).tobytes())
    captures = {}
    for name, (sec, nanosec, _) in zip(STATE_SENSORS, per_sensor, strict=True):
        if (sec, nanosec) == _NO_CAPTURE:
            captures[name] = None
        elif sec < 0 or not 0 <= nanosec < 1_000_000_000:
            raise ValueError(f"state: ({sec}, {nanosec}) is not a capture stamp (sec >= 0, nanosec in [0, 1e9))")
        else:
            captures[name] = sec * 1_000_000_000 + nanosec
    return record, SonarSetStamps(record.stamp_ns, captures, dict(zip(STATE_SENSORS, ranges, strict=True)),
                                  (low, high))


# sonar/set: the tick's stamp, then each sonar's capture stamp in layout order; NaN, NaN for a sonar not in the set.
SONAR_SET_LABEL = ",".join(("tick_sec", "tick_nanosec", *(f"{n}_{part}" for n in SONAR_NAMES
                                                            for part in ("sec", "nanosec"))))
# The sim's sets carry the readings too: after the stamps, the sonars' min_range and max_range, then each sonar's
# range (NaN: no reading in the set). The sim graph's discretiser and recovery read them from here (one message a
# tick instead of seven: readings_from_set); the Range topics stay the interface for everyone else.
SONAR_SET_READINGS_LABEL = ",".join((SONAR_SET_LABEL, "min_range", "max_range", *(f"{n}_range" for n in SONAR_NAMES)))


class SonarSetEncoder:
    """Builds the `sonar/set` message of each tick (one reused message: the sim sends one per tick); with
    `readings`, the layout that carries the readings too (SONAR_SET_READINGS_LABEL)."""

    def __init__(self, readings: bool = False):
        self.msg = Float64MultiArray()
        label = SONAR_SET_READINGS_LABEL if readings else SONAR_SET_LABEL
        n = label.count(",") + 1
        self.msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
        self.readings = readings

    def encode(self, tick_ns: int, captures: Mapping[str, int | None], readings: Mapping[str, float] | None = None,
               range_limits: tuple[float, float] | None = None) -> Float64MultiArray:
        values = [*divmod(tick_ns, 1_000_000_000)]
        for name in SONAR_NAMES:
            c = captures.get(name)
            values += (math.nan, math.nan) if c is None else divmod(c, 1_000_000_000)
        if self.readings:
            values += [*range_limits, *(math.nan if captures.get(n) is None else readings[n] for n in SONAR_NAMES)]
        self.msg.data = [float(v) for v in values]
        return self.msg


def decode_sonar_set(msg: Float64MultiArray) -> SonarSetStamps:
    """The stamps (and readings, where it carries them) of a `sonar/set` message; ValueError for another layout
    or a stamp that is not one."""
    with_readings = bool(msg.layout.dim) and msg.layout.dim[0].label == SONAR_SET_READINGS_LABEL
    _check_layout(msg, SONAR_SET_READINGS_LABEL if with_readings else SONAR_SET_LABEL)
    d = list(msg.data)
    tick = _stamp_of(d[0], d[1])
    if tick is None:
        raise ValueError("sonar/set: the tick stamp is NaN")
    captures = {name: _stamp_of(d[2 + 2 * i], d[3 + 2 * i]) for i, name in enumerate(SONAR_NAMES)}
    if not with_readings:
        return SonarSetStamps(tick, captures)
    n = 2 + 2 * len(SONAR_NAMES)
    return SonarSetStamps(tick, captures, dict(zip(SONAR_NAMES, d[n + 2:], strict=True)), (d[n], d[n + 1]))


def _stamp_of(sec: float, nanosec: float) -> int | None:
    """Integer nanoseconds of a (sec, nanosec) pair of floats; None for NaN, NaN (no reading)."""
    if math.isnan(sec) and math.isnan(nanosec):
        return None
    if not (math.isfinite(sec) and math.isfinite(nanosec) and sec == int(sec) and nanosec == int(nanosec)
            and 0 <= nanosec < 1_000_000_000):
        raise ValueError(f"sonar/set: ({sec}, {nanosec}) is not a stamp (integer sec, nanosec in [0, 1e9))")
    return int(sec) * 1_000_000_000 + int(nanosec)


def _label(cls) -> str:
    return ",".join(f.name for f in fields(cls))


def encode_record(record) -> Float64MultiArray:
    """A CrashEvent, RecoveryEnd or Progress as a labelled Float64MultiArray (ints up to 2**53 stay exact)."""
    msg = Float64MultiArray()
    values = [float(v) for v in astuple(record)]
    msg.layout.dim = [MultiArrayDimension(label=_label(type(record)), size=len(values), stride=len(values))]
    msg.data = values
    return msg


def decode_record(cls, msg: Float64MultiArray):
    _check_layout(msg, _label(cls))
    values = list(msg.data)
    return cls(*(int(v) if f.type is int else v for f, v in zip(fields(cls), values, strict=True)))


def _check_layout(msg, label: str) -> None:
    dims = msg.layout.dim
    n = label.count(",") + 1
    if len(dims) != 1 or dims[0].label != label or len(msg.data) != n:
        got = dims[0].label if dims else "<no layout>"
        raise ValueError(f"expected fields '{label}' ({n} values), got '{got}' with {len(msg.data)} values")
