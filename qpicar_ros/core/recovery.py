"""The report's crash recovery as a tick-by-tick state machine (no ROS).

One tick is one complete sonar set, i.e. one control period. On the tick a
crash is declared (discretise.is_crash on the raw ranges) the controller
returns the crash event and a stop; then, one command per tick:

    stop for `pause_before`
    `reverse_steps` steps of `step_duration`, each reversing at `reverse_speed`
        with a random steering (left / straight / right), only while the rear
        sonar reads at least `rear_clearance` (a blocked step is skipped)
    stop for `pause_after`, the last tick returning `ended=True`

An episode runs from the end of one recovery (or the first tick) to the next
crash; its crash-free duration is crash time minus start time. The recovery
node (nodes/recovery_node.py) and the headless runner (sim_bridge/headless.py) drive this same class.
"""
import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum

import numpy as np

from qpicar_ros.core import params
from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.discretise import Thresholds, is_crash
from qpicar_ros.core.message_records import CrashEvent

STOP = (0.0, 0.0)
# Tick times are sums of floats (0.1 + 0.1 + ...): a phase that should end at
# t ends on the tick at t even if that tick's time is a hair short of it.
_TIME_EPS = 1e-6


class Phase(Enum):
    DRIVING = "driving"
    PAUSE_BEFORE = "pause_before"
    REVERSE = "reverse"
    PAUSE_AFTER = "pause_after"


@dataclass(frozen=True)
class RecoveryConfig:
    thresholds: Thresholds = params.group(Thresholds)
    car: CarModel = params.group(CarModel)  # reverse_speed, max_steering, wheelbase
    reverse_steps: int = params.field(3, "random reverse steps after a crash", low=0, high=20)
    step_duration: float = params.field(0.5, "duration of one reverse step, s", low=0.0, high=10.0)
    # The original code's 1 s, both pauses.
    pause_before: float = params.field(1.0, "stop after the crash before reversing, s", low=0.0, high=10.0)
    pause_after: float = params.field(1.0, "stop after the last reverse step, s", low=0.0, high=10.0)
    rear_clearance: float = params.field(0.20, "reverse only while the rear sonar reads at least this, m",
                                         low=0.0, high=2.55)

    def __post_init__(self):
        if self.reverse_steps < 0:
            raise ValueError(f"reverse_steps must be >= 0, got {self.reverse_steps}")
        for name in ("step_duration", "pause_before", "pause_after", "rear_clearance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite value >= 0, got {value}")
        if not self.car.reverse_speed > 0.0:
            raise ValueError(f"reverse_speed must be > 0, got {self.car.reverse_speed}")


@dataclass(frozen=True)
class RecoveryStep:
    """What one tick of the controller asks for."""

    command: tuple[float, float] | None  # (linear.x, angular.z) to publish, None while driving (agent's turn)
    crash: CrashEvent | None  # the crash just declared on this tick
    active: bool  # recovering after this tick
    ended: bool  # recovery ended on this tick (its command is the last stop)
    episode_start: float  # start time of the controller's current episode (the one a crash just ended)


class RecoveryController:
    """Crash detection, the recovery sequence and the episode bookkeeping, driven by tick()."""

    def __init__(self, config: RecoveryConfig | None = None, seed: int | None = None, first_episode: int = 1,
                 start_time: float | None = None):
        self.config = config or RecoveryConfig()
        self.rng = np.random.default_rng(seed)
        self.episode = first_episode  # number of the episode being driven (or just ended, while recovering)
        self.episode_start = start_time  # None: the first tick starts episode `first_episode`
        self.phase = Phase.DRIVING
        self.steerings: tuple[float, ...] = ()  # drawn at the crash, one per reverse step
        self.steps_reversed = 0  # reverse steps of this recovery that moved the car
        self.steps_skipped = 0  # reverse steps of this recovery skipped because the rear was blocked
        self._step = 0
        self._moved_this_step = False
        self._phase_end = 0.0
        self._last_now: float | None = None
        self.clock_jumps = 0  # times the clock went back (a restarted simulator)

    @property
    def active(self) -> bool:
        return self.phase is not Phase.DRIVING

    def tick(self, now: float, ranges: Mapping[str, float]) -> RecoveryStep:
        """Advance one tick at ROS time `now` (s) with the latest valid ranges (front, diagonals, rear)."""
        if self._last_now is not None and now < self._last_now - _TIME_EPS:
            # A restarted simulator restarts its clock: an episode being driven is dropped (no crash, no row), so
            # is a recovery in progress, and a new episode starts now.
            self.clock_jumps += 1
            if self.active:
                self.episode += 1  # the crashed episode is over
            self.phase, self.episode_start = Phase.DRIVING, now
        self._last_now = now
        if self.episode_start is None:
            self.episode_start = now
        if self.phase is Phase.DRIVING:
            if not is_crash(ranges, self.config.thresholds):
                return RecoveryStep(None, None, False, False, self.episode_start)
            return self._declare_crash(now)
        if self.phase is Phase.PAUSE_BEFORE and self._due(now):
            self._start_step(0, now)
        if self.phase is Phase.REVERSE:
            command = self._reverse(now, ranges)
            if command is not None:
                return RecoveryStep(command, None, True, False, self.episode_start)
        if self.phase is Phase.PAUSE_AFTER and self._due(now):
            return self._end(now)
        return RecoveryStep(STOP, None, True, False, self.episode_start)

    def _declare_crash(self, now: float) -> RecoveryStep:
        cfg = self.config
        event = CrashEvent(episode=self.episode, crash_time=now, duration=now - self.episode_start)
        left, straight, right = cfg.car.max_steering, 0.0, -cfg.car.max_steering
        choices = self.rng.integers(0, 3, size=cfg.reverse_steps)
        self.steerings = tuple((left, straight, right)[int(c)] for c in choices)
        self.steps_reversed = self.steps_skipped = 0
        self.phase, self._phase_end = Phase.PAUSE_BEFORE, now + cfg.pause_before
        return RecoveryStep(STOP, event, True, False, self.episode_start)

    def _reverse(self, now: float, ranges: Mapping[str, float]) -> tuple[float, float] | None:
        """The reverse command of this tick, or None once the steps are over (phase is then PAUSE_AFTER)."""
        cfg = self.config
        while self.phase is Phase.REVERSE:
            if self._due(now):
                self._start_step(self._step + 1, now)
                continue
            if ranges.get("rear", -math.inf) >= cfg.rear_clearance:
                if not self._moved_this_step:
                    self._moved_this_step = True
                    self.steps_reversed += 1
                linear_x, angular_z = cfg.car.twist_for(-cfg.car.reverse_speed, self.steerings[self._step])
                return linear_x, angular_z + 0.0  # + 0.0 turns the straight step's -0.0 into 0.0
            # Rear blocked (or never seen): give up this step; the car does not back into the wall.
            if not self._moved_this_step:
                self.steps_skipped += 1
            self._start_step(self._step + 1, now)
        return None

    def _start_step(self, step: int, now: float) -> None:
        if step >= self.config.reverse_steps:
            self.phase, self._phase_end = Phase.PAUSE_AFTER, now + self.config.pause_after
            return
        self.phase, self._step, self._phase_end = Phase.REVERSE, step, now + self.config.step_duration
        self._moved_this_step = False

    def _end(self, now: float) -> RecoveryStep:
        self.phase = Phase.DRIVING
        self.episode += 1
        self.episode_start = now
        return RecoveryStep(STOP, None, False, True, now)

    def _due(self, now: float) -> bool:
        return now >= self._phase_end - _TIME_EPS
