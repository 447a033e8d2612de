"""One simulated run's poses and crash points, and its pictures (the experiment's evaluation draws with this).

    trace = RunTrace(world.config)
    for each step:  result = world.step(...);  trace.add(result, crashed=<the crash rule fired on this step>)
    trace.write_figure(out / "trajectory_dqn.png", title="DQN (ReLU), greedy, seed 1000")
    trace.write_animation(out / "run_dqn.gif")

The pictures are sim_bridge.reports.trajectory_plots' (the arena of the World's config, the path, red crosses at the
crashes); this module only collects a run from StepResults.
"""
from sim_bridge.reports.trajectory_plots import Arena, write_trajectory_animation, write_trajectory_figure
from sim_bridge.world import StepResult, WorldConfig


def arena_of(config: WorldConfig) -> Arena:
    return Arena(config.arena_radius, tuple(config.circle_obstacles), tuple(config.segment_obstacles))


class RunTrace:
    def __init__(self, config: WorldConfig):
        self.config = config
        self.arena = arena_of(config)
        self.poses: list[tuple[float, float, float, float]] = []  # (t s, x m, y m, yaw rad)
        self.crashes: list[tuple[float, float, float]] = []  # (t s, x m, y m)

    def add(self, result: StepResult, crashed: bool = False) -> None:
        x, y, yaw = result.pose
        self.poses.append((result.time, x, y, yaw))
        if crashed:
            self.crashes.append((result.time, x, y))

    def write_figure(self, path, title: str = "", overwrite: bool = False):
        return write_trajectory_figure(path, self.poses, self.arena, self.crashes, title, overwrite=overwrite)

    def write_animation(self, path, overwrite: bool = False, **options):
        """options: fps, max_frames, trail_s of trajectory_plots.write_trajectory_animation."""
        car = (self.config.car_length, self.config.car_width)
        return write_trajectory_animation(path, self.poses, self.arena, self.crashes, car_size=car,
                                          overwrite=overwrite, **options)
