"""How a policy drives, from its trajectory (no ROS): forward share, laps, coverage, wall distance.

    metrics = driving_metrics(poses, actions, arena_radius=0.725)

`poses` are (x, y, yaw) of the car's centre in the arena frame (origin = arena centre), one per control tick;
`actions` the learning actions taken on the driving ticks (recovery ticks excluded by the caller).
"""
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT

COVERAGE_CELL = 0.05  # m, side of the square cells counted for coverage


@dataclass(frozen=True)
class DrivingMetrics:
    forward_share: float  # share of actions that were "forward" (NaN: no action)
    laps: float  # net turns of the car's position around the arena centre (signed: positive = counter-clockwise)
    coverage: float  # share of the arena's cells (COVERAGE_CELL squares with their centre inside it) visited
    mean_wall_distance: float  # m, mean distance of the car's centre from the circular wall


def driving_metrics(poses: Sequence[tuple[float, float, float]], actions: Sequence[int],
                    arena_radius: float) -> DrivingMetrics:
    forward_share = sum(a == ACTION_FORWARD for a in actions) / len(actions) if actions else math.nan
    turned, previous = 0.0, None
    cells = set()
    wall = 0.0
    for x, y, _ in poses:
        angle = math.atan2(y, x)
        if previous is not None:
            turned += math.atan2(math.sin(angle - previous), math.cos(angle - previous))  # the short way round
        previous = angle
        cells.add((math.floor(x / COVERAGE_CELL), math.floor(y / COVERAGE_CELL)))
        wall += arena_radius - math.hypot(x, y)
    return DrivingMetrics(
        forward_share=forward_share,
        laps=turned / (2.0 * math.pi),
        coverage=len(cells) / arena_cells(arena_radius) if poses else 0.0,
        mean_wall_distance=wall / len(poses) if poses else math.nan,
    )


def arena_cells(arena_radius: float) -> int:
    """Cells whose centre lies inside the arena: coverage's denominator."""
    n = math.ceil(arena_radius / COVERAGE_CELL)
    return sum(1 for i in range(-n, n) for j in range(-n, n)
               if math.hypot((i + 0.5) * COVERAGE_CELL, (j + 0.5) * COVERAGE_CELL) < arena_radius)


def action_of_command(linear_x: float, angular_z: float) -> int | None:
    """The learning action behind a cmd_vel, or None for a stop or recovery's reverse (not a driving tick).

    Every learning action drives forward (CarModel.action_twist): straight is ACTION_FORWARD, a positive yaw rate
    left, a negative one right. The headless runner and the experiment's ROS monitor both classify with this.
    """
    if not linear_x > 0.0:
        return None
    return ACTION_FORWARD if angular_z == 0.0 else (ACTION_LEFT if angular_z > 0.0 else ACTION_RIGHT)


class DrivingLog:
    """A run's poses (t, x, y, yaw), the actions of its driving ticks and its crash points (t, x, y)."""

    def __init__(self):
        self.poses: list[tuple[float, float, float, float]] = []
        self.actions: list[int] = []
        self.crashes: list[tuple[float, float, float]] = []
        # {reward name: mean per step} of the agent's transitions, where the runner can see the agent's core
        # (headless: AgentCore.reward_per_step; the ROS graph's agent is in another process: left empty).
        self.rewards: dict[str, float] = {}

    def pose(self, t: float, x: float, y: float, yaw: float) -> None:
        self.poses.append((t, x, y, yaw))

    def command(self, linear_x: float, angular_z: float) -> None:
        action = action_of_command(linear_x, angular_z)
        if action is not None:
            self.actions.append(action)

    def crash(self, t: float) -> None:
        """A crash at time t, placed at the latest pose (the car stands there when the crash rule fires)."""
        x, y = self.poses[-1][1:3] if self.poses else (math.nan, math.nan)
        self.crashes.append((t, x, y))

    def metrics(self, arena_radius: float, t_end: float = math.inf) -> DrivingMetrics:
        """The metrics of the poses up to t_end and of the actions (all of them: a ROS run stops ticks after it)."""
        return driving_metrics([p[1:] for p in self.poses if p[0] <= t_end], self.actions, arena_radius)

    def record(self, arena_radius: float, t_end: float = math.inf) -> dict:
        """The metrics and the per-step rewards (`reward_<name>`) as one plain dict (results.json)."""
        return {**asdict(self.metrics(arena_radius, t_end)),
                **{f"reward_{name}": value for name, value in self.rewards.items()}}
