"""A row without ROS: sim_bridge.headless runs the nodes' core classes in one loop (msg_notes/experiment.md)."""
import time
from collections.abc import Callable

from sim_bridge.experiment.memory import rusage_peak_kb
from sim_bridge.experiment.specs import RunSpec


def train_headless(spec: RunSpec, overrides: dict, progress: Callable[[float, int, float], None] | None = None):
    """(simulated s, wall s, {"self": peak kB}, the run's DrivingLog); progress(sim_time, crashes, mean_duration)
    now and then."""
    from sim_bridge.headless import HeadlessRun

    run = HeadlessRun(overrides)
    started = time.monotonic()
    run.run_until(spec.minutes * 60.0, progress)
    run.close()
    run.log.rewards = run.agent.reward_per_step()
    wall = time.monotonic() - started
    return run.sim_time, wall, rusage_peak_kb(), run.log
