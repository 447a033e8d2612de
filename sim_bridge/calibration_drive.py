"""One calibration run (no ROS): a fixed policy driven through the report's crash rule and recovery in the World.

sim_bridge/calibration.py builds the tables and the command line on it (and re-exports drive).
"""
import dataclasses
import math
import statistics
from collections.abc import Callable, Sequence

from qpicar_ros.core.discretise import Thresholds, levels
from qpicar_ros.core.layout import SONAR_NAMES
from qpicar_ros.core.recovery import RecoveryConfig, RecoveryController
from qpicar_ros.core.sonar_input import valid_range
from qpicar_ros.learning.reward import REWARDS
from sim_bridge.reports.driving_metrics import driving_metrics
from sim_bridge.world import World, WorldConfig

EXTENSION_LIMIT = 4  # the floor-mean extension of a run stops at this many times its length

# A policy: (episodes finished so far, the five state levels) -> action; it owns its random generator.
Policy = Callable[[int, Sequence[int]], int]


def drive(config: WorldConfig, policy: Policy, sim_seconds: float, seed: int = 0,
          min_episodes_from: tuple[int, int] | None = None) -> dict:
    """Drive `policy` with the report's crash rule and recovery for `sim_seconds` of simulated time.

    The crash rule, the recovery and the policy's levels see each sonar's latest valid reading (REP 117; a NaN keeps
    the previous one), as the discretiser's and the recovery node's inputs hold them. Besides the episodes it
    returns the driving metrics (sim_bridge.reports.driving_metrics) and the mean per-step reward of every reward of
    qpicar_ros.learning.reward over the driving ticks (each action scored with the levels it led to).
    With min_episodes_from = (n, first) the run goes on past sim_seconds until n episodes numbered >= first have
    ended (for the epsilon-floor mean), at most to EXTENSION_LIMIT x sim_seconds (a car that never crashes must
    not run forever).
    """
    world = World(config, seed=seed)
    recovery = RecoveryController(RecoveryConfig(car=config.car), seed=seed + 1)
    result = world.reset()
    latest = dict.fromkeys(SONAR_NAMES, math.inf)
    durations, in_time, pending = [], None, None
    thresholds = Thresholds()
    tally = _DriveTally()

    def more():
        if result.time < sim_seconds:
            return True
        if min_episodes_from is None or result.time >= EXTENSION_LIMIT * sim_seconds:
            return False
        n, first = min_episodes_from
        return len(durations) - (first - 1) < n

    while more():
        _hold_valid(latest, result.readings, config)
        state = levels(latest, thresholds)
        if pending is not None:  # the previous driving tick's action, scored with the state it led to
            tally.score(pending, state)
            pending = None
        step = recovery.tick(result.time, latest)
        if step.crash is not None:
            durations.append(step.crash.duration)
        if step.command is None:
            pending = policy(len(durations), state)
            command = config.car.action_twist(pending)
            tally.drove(result, pending, record=in_time is None)
        else:
            command = step.command
        result = world.step(*command)
        if in_time is None and result.time >= sim_seconds:
            in_time = len(durations)
    in_time = len(durations) if in_time is None else in_time
    return tally.summary(durations, in_time, sim_seconds, config.arena_radius)


def _hold_valid(latest: dict[str, float], readings: dict[str, float], config: WorldConfig) -> None:
    """Keep each sonar's latest valid reading (REP 117): an invalid one (NaN) leaves the previous in place."""
    for name, value in readings.items():
        distance = valid_range(value, config.sonar_min_range, config.sonar_max_range)
        if distance is not None:
            latest[name] = distance


@dataclasses.dataclass
class _DriveTally:
    """What drive() counts over the driving ticks: wall contact, the poses and actions, every reward's sum."""

    contacts: int = 0
    ticks: int = 0
    poses: list = dataclasses.field(default_factory=list)
    actions: list = dataclasses.field(default_factory=list)
    reward_sums: dict = dataclasses.field(default_factory=lambda: dict.fromkeys(REWARDS, 0.0))

    def score(self, action: int, state) -> None:
        for name, reward in REWARDS.items():
            self.reward_sums[name] += reward(action, state)

    def drove(self, result, action: int, record: bool) -> None:
        """One driving tick; `record` while still within sim_seconds (the metrics cover only that span)."""
        self.contacts += result.contact
        self.ticks += 1
        if record:
            self.poses.append(result.pose)
            self.actions.append(action)

    def summary(self, durations: list[float], in_time: int, sim_seconds: float, arena_radius: float) -> dict:
        ticks = max(self.ticks, 1)
        return {
            "durations": durations[:in_time],  # the episodes that ended within sim_seconds
            "all_durations": durations,
            "episodes": in_time,
            "mean_duration": statistics.fmean(durations[:in_time]) if in_time else math.nan,
            "median_duration": statistics.median(durations[:in_time]) if in_time else math.nan,
            "driving_ticks_in_contact": self.contacts / ticks,
            "sim_seconds": sim_seconds,
            "metrics": driving_metrics(self.poses, self.actions, arena_radius),
            "mean_reward": {name: total / ticks for name, total in self.reward_sums.items()},
        }
