"""The project's own records, as plain frozen dataclasses (no ROS; msg_notes/topics.md).

ros/messages.py encodes them to and decodes them from std_msgs; the ROS-free core
(recovery, the tick, the headless runner) only ever sees these.
"""
from collections.abc import Mapping
from dataclasses import dataclass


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

    @classmethod
    def at(cls, levels, crash: bool, stamp_ns: int) -> "StateRecord":
        """A record stamped `stamp_ns` (integer nanoseconds)."""
        return cls(tuple(levels), bool(crash), *divmod(stamp_ns, 1_000_000_000))


@dataclass(frozen=True)
class SonarSetStamps:
    """One sonar set (`sonar/set`): the tick it belongs to and the capture stamp of each sonar's reading in it.

    Stamps are integer nanoseconds; a sonar without a reading in this set (a channel the hardware driver could
    not read) is None. The tick stamp is the set's identity: the state and the stamped cmd_vel carry it.
    """

    tick_ns: int
    captures: Mapping[str, int | None]
    # A set that carries its readings too (the sim's): each sonar's range (NaN where it has no reading) and the
    # sonars' shared [min_range, max_range] (m); None for a set of stamps only (the hardware node's).
    readings: Mapping[str, float] | None = None
    range_limits: tuple[float, float] | None = None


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
