"""Sonar readings in, complete fresh sonar sets out: REP 117 validation, sets by stamp, staleness (no ROS).

Every consumer of the sonars (the discretiser, the recovery, the agent's ranges
input, the headless runner and the Gymnasium env through qpicar_ros.core.tick)
reads them through this one module.
"""
import math
from collections.abc import Iterable, Mapping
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


def capture_stamps(capture_times: Mapping[str, float]) -> dict[str, int]:
    """Each reading's capture time (s) as its stamp, integer ns, as the sim publishes it and the headless loop and
    the env feed it. A reading captured before the clock's start (on the car profile the board pinged the first
    tick's readings up to a cycle before the World's time 0) is stamped 0: ROS time is never negative (rclpy's and
    rclcpp's Time refuse it), and such readings all see the start pose (msg_notes/topics.md, "Capture times")."""
    return {name: max(0, round(t * 1e9)) for name, t in capture_times.items()}


KEPT_READINGS = 16  # per sensor, the readings kept by stamp for the sets still to come (set mode)


class SonarSet:
    """The readings of one sonar set, and whether every required sensor has reported in it.

    Set mode (once a `sonar/set` message came, `tick`): the message names the set, by the tick's stamp,
    and the capture stamp of each sensor's reading in it (msg_notes/topics.md, "Capture times"). The
    last KEPT_READINGS readings of each sensor are kept by stamp; the set is complete when its message
    has come and, for every required sensor, a reading with the stamp it names. A reading the board held
    (not pinged since the last tick) repeats its stamp and value with every tick, and each set waits for a
    copy of its own (see complete). A newer
    `sonar/set` replaces a set left incomplete (`incomplete_sets`); an older one than the newest seen comes
    too late and is not used (`late_sets`).

    Stamp mode (a driver that sends no `sonar/set`): a set is the readings that share a stamp, as the
    simulator with the ideal profile and older drivers stamp them. A reading with a newer stamp starts a
    new set (a set left incomplete is dropped); one with an older stamp arrives too late and is not used
    (`late`).

    Either way, grouping by stamps matters when a node falls behind on one topic: messages of different
    topics arrive in any order, and sets made of whatever arrived last would mix two ticks. An invalid
    reading (`arrived`) counts toward its set, the sensor's last valid value standing in for it. Stamps
    may be any comparable numbers; the nodes pass integer nanoseconds.
    """

    def __init__(self, required: Iterable[str]):
        self.required = tuple(required)
        self.latest: dict[str, float] = {}
        self.stamp = None  # stamp of the set being collected (set mode: the newest set's tick)
        self.late = 0  # stamp mode: readings older than the set being collected, not used
        self.late_sets = 0  # set mode: sonar/set messages older than the newest one seen, not used
        self.incomplete_sets = 0  # set mode: sets replaced by a newer one before all their readings came
        self.by_tick = False  # set mode
        self._fresh: set[str] = set()
        self._taken = False
        self._names: dict = {}  # set mode: the capture stamp of each sensor's reading in the newest set
        # name -> {stamp: [distance or None (invalid), copies arrived, sets that named it]}
        self._kept: dict[str, dict] = {name: {} for name in self.required}

    def update(self, name: str, distance: float, stamp) -> bool:
        """Use a valid reading; False when it arrived too late for its set (not used)."""
        self._keep(name, stamp, distance)
        if self.by_tick:
            return True
        if not self._join(stamp):
            return False
        self.latest[name] = distance
        self._fresh.add(name)
        return True

    def arrived(self, name: str, stamp) -> None:
        """`name` reported an invalid reading: it counts toward its set, its last valid reading stands."""
        self._keep(name, stamp, None)
        if not self.by_tick and self._join(stamp):
            self._fresh.add(name)

    def _keep(self, name: str, stamp, distance: float | None) -> None:
        # Kept in stamp mode too: the readings of the first set arrive before its sonar/set message.
        entry = self._entry(name, stamp)
        entry[0] = distance
        entry[1] += 1

    def _entry(self, name: str, stamp) -> list:
        kept = self._kept[name]
        entry = kept.get(stamp)
        if entry is None:
            entry = kept[stamp] = [None, 0, 0]
            if len(kept) > KEPT_READINGS:
                del kept[next(iter(kept))]  # the oldest kept (insertion order; a held reading keeps its place)
        return entry

    def tick(self, tick, captures) -> bool:
        """A `sonar/set`: the set stamped `tick` is the readings stamped captures[name] (None: `name` has no
        reading in it). False when it is older than the newest set seen (late, not used)."""
        taken = False
        if not self.by_tick:
            self.by_tick = True
            # Its readings shared the tick's stamp (ideal, or the first tick: all stamped 0) and made a set by equal
            # stamps already: it was handed out.
            taken = self._taken and self.stamp == tick
            self.stamp = None
        if self.stamp is not None and tick <= self.stamp:
            if tick < self.stamp:
                self.late_sets += 1
                return False
            return True  # that set again
        if self.stamp is not None and not self._taken:
            self.incomplete_sets += 1
        self.stamp, self._names, self._taken = tick, captures, taken
        for name in self.required:  # each set takes a copy of its readings that arrived for it (see complete)
            if captures.get(name) is not None:
                self._entry(name, captures[name])[2] += 1
        return True

    @property
    def captures(self) -> dict:
        """Set mode: the capture stamp of each sensor's reading in the newest set (None: no reading in it)."""
        return self._names

    def collecting(self, name: str) -> bool:
        """Whether a reading of `name` would complete the set being collected rather than start the next one."""
        return not self.by_tick and self.stamp is not None and not self._taken and name not in self._fresh

    def restart(self) -> None:
        """Forget the set being collected and the readings kept: the next reading or set starts afresh."""
        self.stamp, self._fresh, self._taken, self._names = None, set(), False, {}
        for kept in self._kept.values():
            kept.clear()

    def _join(self, stamp) -> bool:
        if self.stamp is None or stamp > self.stamp:
            self.stamp, self._fresh, self._taken = stamp, set(), False
        elif stamp < self.stamp:
            self.late += 1
            return False
        return True

    def complete(self) -> bool:
        if self._taken:
            return False
        if not self.by_tick:
            return all(name in self._fresh and name in self.latest for name in self.required)
        if self.stamp is None:
            return False
        # A copy of each reading per set that named it: a held reading is sent again with every tick, so a set
        # that overtook its tick's copy waits for it. That matters where two readings share a stamp (the pings
        # before the World's time 0, all stamped 0: capture_stamps): the set must not take the older one.
        for name in self.required:
            stamp = self._names.get(name)
            entry = None if stamp is None else self._kept[name].get(stamp)
            if entry is None or entry[1] < entry[2] or (entry[0] is None and name not in self.latest):
                return False
        return True

    def take(self) -> tuple[dict[str, float], float]:
        """The latest readings and the set's stamp (set mode: its tick's); the set is handed out once."""
        self._taken = True
        if self.by_tick:
            for name in self.required:
                distance = self._kept[name][self._names[name]][0]
                if distance is not None:
                    self.latest[name] = distance
        return dict(self.latest), self.stamp


ULTRASOUND = 0  # sensor_msgs/Range.ULTRASOUND (this module is ROS-free)
STAMP_TOLERANCE = 5.0  # s: a stamp further than this from the receiver's clock is not trusted
NO_ECHO_TIMEOUT = 30.0  # s: a sonar reading only +inf for longer than this is flagged


@dataclass
class SensorHealth:
    valid: int = 0  # valid readings used (or, for a sensor outside the set, received)
    invalid: int = 0  # NaN, negative or out-of-[min, max] readings received (REP 117), not used
    bad_stamps: int = 0  # readings stamped further than the tolerance from the clock, not used
    unstamped: int = 0  # readings stamped 0, dated by their receive time (used)
    late: int = 0  # valid readings older than the set being collected, not used
    refused: int = 0  # readings from another frame or of another radiation type, not used
    last_refusal: str = ""  # why the last one was refused
    last_value: float = math.nan  # last reading as received
    last_valid_time: float | None = None  # clock time (s) of the last valid reading
    no_echo_since: float | None = None  # clock time (s) since which every valid reading was +inf


class SonarInput:
    """Sonar readings in, complete fresh sets out: REP 117 validation, counters, staleness (no ROS).

    `required` sensors make up a set; every `monitored` one (a superset) must
    have had a valid reading within `stale_timeout` seconds of the caller's
    clock, else the input is stale and no set is handed out. A sensor never
    heard from counts from the first time the input is used, so a node that
    starts before its sensors goes stale after `stale_timeout`, not at once.

    Stamps are integer nanoseconds on the caller's clock. A stamp further than
    `stamp_tolerance` s from `now` (future or past) is an invalid reading: it
    is counted and never reaches the set, so one bad stamp cannot hold the set
    hostage. Stamp 0 (a driver that does not stamp) is dated by the receive
    time, and counted, unless the clock is itself within `stamp_tolerance` of 0
    (the simulator's first tick is stamped 0 on /clock time). A clock at 0 (ROS time before the first /clock) knows no
    time: stamps are then taken as they are. msg_notes/faults.md, "Stamps".

    `sonar_set` takes a tick's `sonar/set` (its tick stamp checked against the clock in the same way): from the
    first one on, sets are the readings it names by capture stamp (SonarSet, msg_notes/topics.md "Capture times").
    """

    def __init__(self, required: Iterable[str], monitored: Iterable[str], stale_timeout: float,
                 stamp_tolerance: float = STAMP_TOLERANCE, no_echo_timeout: float = NO_ECHO_TIMEOUT):
        self.sonars = SonarSet(required)
        self.health = {name: SensorHealth() for name in monitored}
        missing = set(self.sonars.required) - set(self.health)
        if missing:
            raise ValueError(f"required sensors {sorted(missing)} are not monitored")
        if not stale_timeout > 0.0:
            raise ValueError(f"stale_timeout must be > 0, got {stale_timeout}")
        self.stale_timeout = stale_timeout
        self.stamp_tolerance_ns = round(stamp_tolerance * 1e9)
        self.no_echo_timeout = no_echo_timeout
        self.bad_sets = 0  # sonar/set messages whose tick stamp was further than the tolerance from the clock
        self._started: float | None = None

    def reading(self, name: str, value: float, min_range: float, max_range: float, stamp, now: float) -> bool:
        """Record one reading of `name` received at clock time `now`; False when it is not used."""
        self._start(now)
        health = self.health[name]
        health.last_value = value
        stamp = self._trusted_stamp(name, health, stamp, now)
        if stamp is None:
            return False
        distance = valid_range(value, min_range, max_range)
        if distance is None:
            health.invalid += 1
            if name in self.sonars.required:
                self.sonars.arrived(name, stamp)
            return False
        if name in self.sonars.required and not self.sonars.update(name, distance, stamp):
            health.late += 1  # not used, so not counted valid: health says what the set uses
            return False
        health.valid += 1
        health.last_valid_time = now
        if distance != math.inf:
            health.no_echo_since = None
        elif health.no_echo_since is None:
            health.no_echo_since = now
        return True

    def sonar_set(self, tick, captures, now: float) -> bool:
        """A `sonar/set` received at clock time `now`: which readings make up the set stamped `tick`
        (integer ns; `captures` maps each sonar to its reading's capture stamp, None when not in the set).
        False when it is not used: its tick stamp too far from the clock (`bad_sets`) or late."""
        self._start(now)
        now_ns = round(now * 1e9)
        if now_ns != 0:  # a clock at 0 knows no time: nothing to compare with
            if abs(tick - now_ns) > self.stamp_tolerance_ns:
                self.bad_sets += 1
                return False
            self._forget_future_set(now_ns)
        return self.sonars.tick(tick, captures)

    def refuse(self, name: str, reason: str, now: float) -> None:
        """A reading of `name` that is not this sonar's (another frame or radiation type): counted, not used."""
        self._start(now)
        health = self.health[name]
        health.refused += 1
        health.last_refusal = reason

    def _trusted_stamp(self, name: str, health: SensorHealth, stamp, now: float):
        """The stamp to group the reading by, or None when the stamp is not to be trusted (counted)."""
        now_ns = round(now * 1e9)
        if stamp == 0 and now_ns > self.stamp_tolerance_ns:  # near clock 0, stamp 0 is simulated time's first tick
            health.unstamped += 1
            sonars = self.sonars
            if sonars.collecting(name):
                return sonars.stamp  # completes the set being collected, as a stamped reading of its tick would
            return now_ns if sonars.stamp is None else max(now_ns, sonars.stamp + 1)
        if now_ns == 0:
            return stamp  # no clock yet: nothing to compare with
        if abs(stamp - now_ns) > self.stamp_tolerance_ns:
            health.bad_stamps += 1
            return None
        self._forget_future_set(now_ns)
        return stamp

    def _forget_future_set(self, now_ns: int) -> None:
        if self.sonars.stamp is not None and self.sonars.stamp - now_ns > self.stamp_tolerance_ns:
            self.sonars.restart()  # a set from the future (taken in before the clock ran, or the clock went back)

    def no_echo_for(self, name: str, now: float) -> float:
        """Seconds `name` has read only +inf (no echo), 0 when its last valid reading was finite."""
        since = self.health[name].no_echo_since
        return 0.0 if since is None else max(0.0, now - since)

    def condition(self, name: str, now: float, stale: bool) -> tuple[str, str]:
        """("ok" | "warn" | "error", message) of `name`, for /diagnostics: what its readings did to the input."""
        health = self.health[name]
        if stale:
            return "error", "stale: no valid reading"
        problems = []
        if health.bad_stamps:
            problems.append(f"{health.bad_stamps} reading(s) stamped more than "
                            f"{self.stamp_tolerance_ns * 1e-9:g} s from the clock, not used")
        if health.refused:
            problems.append(f"{health.refused} reading(s) refused ({health.last_refusal})")
        if self.no_echo_for(name, now) > self.no_echo_timeout:
            problems.append(f"stuck at no echo (+inf) for {self.no_echo_for(name, now):.0f} s")
        if health.unstamped:
            problems.append(f"unstamped: {health.unstamped} reading(s) stamped 0, dated by their receive time")
        if health.invalid:
            problems.append("invalid readings seen")
        return ("warn", "; ".join(problems)) if problems else ("ok", "ok")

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

    def take_fresh(self, now: float) -> tuple[dict[str, float], int] | None:
        """(latest ranges, newest stamp) when a fresh set is complete and nothing is stale, else None."""
        if not self.sonars.complete() or self.stale(now):
            return None
        return self.sonars.take()

    def _start(self, now: float) -> None:
        if self._started is None or self._started > now:
            self._started = now
