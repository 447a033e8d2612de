"""Sonar readings in, complete fresh sonar sets out: REP 117 validation, sets by stamp, staleness (no ROS).

Every consumer of the sonars (the discretiser, the recovery, the agent's ranges
input, the headless runner and the Gymnasium env through qpicar_ros.tick)
reads them through this one module.
"""
import math
from collections.abc import Iterable
from dataclasses import dataclass


def valid_range(value: float, min_range: float, max_range: float) -> float | None:
    """A REP 117 reading as a distance, or None when it is invalid.

    +inf (no echo within range) and -inf (too close to measure) are valid
    readings; NaN, negative values and finite values outside [min, max] are not.
    """
    if math.isnan(value):
        return None
    if math.isinf(value):
        return value
    if value < 0.0 or value < min_range or value > max_range:
        return None
    return value


class SonarSet:
    """The readings of one sonar set (one stamp), and whether every required sensor has reported in it.

    A set is the readings that share a stamp: the simulator stamps a tick's
    six sonars with the tick's time, the hardware driver one poll's with the
    poll's time. A reading with a newer stamp starts a new set (a set left
    incomplete is dropped); one with an older stamp arrives too late and is
    not used (`late`). Grouping by stamp matters when a node falls behind on
    one topic: messages of different topics arrive in any order, and sets made
    of whatever arrived last would mix two ticks. An invalid reading
    (`arrived`) counts toward its set, the sensor's last valid value standing
    in for it. Stamps may be any comparable numbers; the nodes pass integer
    nanoseconds.
    """

    def __init__(self, required: Iterable[str]):
        self.required = tuple(required)
        self.latest: dict[str, float] = {}
        self.stamp = None  # stamp of the set being collected
        self.late = 0  # readings older than the set being collected, not used
        self._fresh: set[str] = set()
        self._taken = False

    def update(self, name: str, distance: float, stamp) -> None:
        if self._join(stamp):
            self.latest[name] = distance
            self._fresh.add(name)

    def arrived(self, name: str, stamp) -> None:
        """`name` reported an invalid reading: it counts toward its set, its last valid reading stands."""
        if self._join(stamp):
            self._fresh.add(name)

    def _join(self, stamp) -> bool:
        if self.stamp is None or stamp > self.stamp:
            self.stamp, self._fresh, self._taken = stamp, set(), False
        elif stamp < self.stamp:
            self.late += 1
            return False
        return True

    def complete(self) -> bool:
        return not self._taken and all(name in self._fresh and name in self.latest for name in self.required)

    def take(self) -> tuple[dict[str, float], float]:
        """The latest readings and the set's stamp; the set is handed out once."""
        self._taken = True
        return dict(self.latest), self.stamp


@dataclass
class SensorHealth:
    valid: int = 0  # valid readings received
    invalid: int = 0  # NaN, negative or out-of-[min, max] readings received (REP 117), not used
    last_value: float = math.nan  # last reading as received
    last_valid_time: float | None = None  # clock time (s) of the last valid reading


class SonarInput:
    """Sonar readings in, complete fresh sets out: REP 117 validation, counters, staleness (no ROS).

    `required` sensors make up a set; every `monitored` one (a superset) must
    have had a valid reading within `stale_timeout` seconds of the caller's
    clock, else the input is stale and no set is handed out. A sensor never
    heard from counts from the first time the input is used, so a node that
    starts before its sensors goes stale after `stale_timeout`, not at once.
    """

    def __init__(self, required: Iterable[str], monitored: Iterable[str], stale_timeout: float):
        self.sonars = SonarSet(required)
        self.health = {name: SensorHealth() for name in monitored}
        missing = set(self.sonars.required) - set(self.health)
        if missing:
            raise ValueError(f"required sensors {sorted(missing)} are not monitored")
        if not stale_timeout > 0.0:
            raise ValueError(f"stale_timeout must be > 0, got {stale_timeout}")
        self.stale_timeout = stale_timeout
        self._started: float | None = None

    def reading(self, name: str, value: float, min_range: float, max_range: float, stamp, now: float) -> bool:
        """Record one reading of `name` received at clock time `now`; False when it is invalid (not used)."""
        self._start(now)
        health = self.health[name]
        health.last_value = value
        distance = valid_range(value, min_range, max_range)
        if distance is None:
            health.invalid += 1
            if name in self.sonars.required:
                self.sonars.arrived(name, stamp)
            return False
        health.valid += 1
        health.last_valid_time = now
        if name in self.sonars.required:
            self.sonars.update(name, distance, stamp)
        return True

    def age(self, name: str, now: float) -> float:
        """Seconds since the last valid reading of `name` (since the first use if it never had one)."""
        self._start(now)
        health = self.health[name]
        if health.last_valid_time is not None and health.last_valid_time > now:
            health.last_valid_time = now  # the clock went back (a restarted simulator): count from now
        return now - (self._started if health.last_valid_time is None else health.last_valid_time)

    def stale(self, now: float) -> tuple[str, ...]:
        """The monitored sensors without a valid reading for more than stale_timeout."""
        return tuple(name for name in self.health if self.age(name, now) > self.stale_timeout)

    def take_fresh(self, now: float) -> tuple[dict[str, float], object] | None:
        """(latest ranges, newest stamp) when a fresh set is complete and nothing is stale, else None."""
        if not self.sonars.complete() or self.stale(now):
            return None
        return self.sonars.take()

    def _start(self, now: float) -> None:
        if self._started is None or self._started > now:
            self._started = now
