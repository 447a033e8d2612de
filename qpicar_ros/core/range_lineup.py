"""The agent's ranges of a state (input=ranges, car): the state sensors' readings lined up with the state by stamps.

Sonar input rather than learning: AgentSide (tick.py) keeps one, and it needs only the sonar sets (sonar_input.py).
"""
from qpicar_ros.core.layout import STATE_SENSORS
from qpicar_ros.core.sonar_input import SonarSet


class RangeLineup:
    """The ranges of the state sensors that belong to a state, lined up with it by stamps (input=ranges).

    Once a `sonar/set` came (`sonar_set`): the ranges of the set whose tick stamp the state carries, matched
    by capture stamps as the discretiser matches them (qpicar_ros.core.sonar_input.SonarSet). Before (a driver
    without `sonar/set`): the latest valid range of each sensor, which belongs to a state when every sensor
    has a reading no older than `window` seconds before the state's stamp. Stamps are integer nanoseconds.
    """

    def __init__(self, window: float):
        self.window_ns = round(window * 1e9)
        self.latest: dict[str, tuple[float, int]] = {}  # without sonar/set: name -> (range, stamp)
        self.sets = SonarSet(STATE_SENSORS)
        self._set: tuple[dict[str, float], int] | None = None  # (ranges, tick) of the newest complete set
        self._captured: dict[str, int] = {}  # with sonar/set: capture stamp of each sensor's reading in use

    def update(self, name: str, distance: float | None, stamp_ns: int) -> None:
        """A reading of `name`; None (invalid) keeps the last valid range but counts as arrived."""
        if distance is None:
            self.sets.arrived(name, stamp_ns)
            if name not in self.latest:
                return
            distance = self.latest[name][0]
        else:
            self.sets.update(name, distance, stamp_ns)
        self.latest[name] = (distance, stamp_ns)

    def sonar_set(self, tick_ns: int, captures) -> None:
        self.sets.tick(tick_ns, captures)

    def ready(self, stamp_ns: int) -> bool:
        if self.sets.by_tick:
            return self._newest_set() is not None and self._set[1] >= stamp_ns
        return all(name in self.latest and self.latest[name][1] >= stamp_ns - self.window_ns
                   for name in STATE_SENSORS)

    def ranges(self) -> dict[str, float] | None:
        if self.sets.by_tick:
            return None if self._newest_set() is None else self._set[0]
        if not all(name in self.latest for name in STATE_SENSORS):
            return None
        return {name: self.latest[name][0] for name in STATE_SENSORS}

    def ages(self, stamp_ns: int) -> dict[str, float] | None:
        """Each range's age (s) at the state stamped `stamp_ns`: the stamp minus its reading's capture stamp."""
        if self.sets.by_tick:
            if self._newest_set() is None:
                return None
            stamp_ns, captured = self._set[1], self._captured
        else:
            if not all(name in self.latest for name in STATE_SENSORS):
                return None
            captured = {name: self.latest[name][1] for name in STATE_SENSORS}
        return {name: (stamp_ns - captured.get(name, stamp_ns)) * 1e-9 for name in STATE_SENSORS}

    def _newest_set(self):
        if self.sets.complete():
            self._set = self.sets.take()
            # A sensor the set names no reading of keeps the capture stamp of the reading that stands for it.
            self._captured.update({n: c for n, c in self.sets.captures.items() if c is not None})
        return self._set
