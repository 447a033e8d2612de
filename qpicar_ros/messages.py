"""Encoding of the project's own topics in standard messages (see msg_notes/topics.md).

Without a custom interface package (it cannot be built on the pip route), the
state, crash and progress records travel as std_msgs multi-arrays whose one
dimension's label names the fields in order. Decoding checks that label, so
a publisher of another layout is refused instead of misread.
"""
from dataclasses import astuple, dataclass, fields

from std_msgs.msg import Float64MultiArray, Int32MultiArray, MultiArrayDimension

from qpicar_ros.layout import STATE_SENSORS


def stamp_ns(msg) -> int:
    """The header stamp of a stamped message in integer nanoseconds."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@dataclass(frozen=True)
class StateRecord:
    """One learning state: the five levels, the crash flag and the stamp of the newest reading."""

    levels: tuple[int, ...]
    crash: bool
    stamp_sec: int
    stamp_nanosec: int

    @property
    def stamp(self) -> float:
        return self.stamp_sec + self.stamp_nanosec * 1e-9

    @property
    def stamp_ns(self) -> int:
        return self.stamp_sec * 1_000_000_000 + self.stamp_nanosec


STATE_LABEL = ",".join((*STATE_SENSORS, "crash", "stamp_sec", "stamp_nanosec"))


def encode_state(record: StateRecord) -> Int32MultiArray:
    msg = Int32MultiArray()
    values = [*record.levels, int(record.crash), record.stamp_sec, record.stamp_nanosec]
    msg.layout.dim = [MultiArrayDimension(label=STATE_LABEL, size=len(values), stride=len(values))]
    msg.data = values
    return msg


def decode_state(msg: Int32MultiArray) -> StateRecord:
    _check_layout(msg, STATE_LABEL)
    d = list(msg.data)
    n = len(STATE_SENSORS)
    if any(lv not in (-1, 0, 1, 2) for lv in d[:n]):
        raise ValueError(f"state levels must be -1..2, got {d[:n]}")
    return StateRecord(tuple(d[:n]), bool(d[n]), d[n + 1], d[n + 2])


@dataclass(frozen=True)
class CrashEvent:
    episode: int
    crash_time: float  # ROS time of the crash, s
    duration: float  # crash-free duration of the episode that ended, s


@dataclass(frozen=True)
class RecoveryEnd:
    """Recovery commanded every tick up to the sonar set stamped `stamp_*`; the next episode is `episode`.

    The agent answers only states stamped later: recovery/active=false alone
    (a Bool, no stamp) cannot tell it which tick recovery answered last.
    """

    episode: int
    stamp_sec: int
    stamp_nanosec: int

    @property
    def stamp_ns(self) -> int:
        return self.stamp_sec * 1_000_000_000 + self.stamp_nanosec


@dataclass(frozen=True)
class Progress:
    episode: int
    epsilon: float
    duration: float  # crash-free duration of the last episode, s
    mean_duration: float  # mean over the last episodes, s
    loss: float  # mean training loss of the last episode (NaN for none)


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
