"""One run of a sweep: train one configuration on one seed, with its greedy learning curve.

`execute(task)` is the one function every backend calls (a local worker process or a Ray task):
plain data in (SweepSpec fields, configuration, seed, folder), plain data out (the run's record),
so its results do not depend on where it ran. Only `timing` differs between machines.

Headless, training advances in stretches of K simulated minutes; between two, the policy is saved to
a temporary file and driven greedily (learn=false, its own seeds, a HeadlessRun of its own) for up to
`eval_minutes` or its first crash. That drive is not training time and touches none of the training
run's random streams (numpy Generators of its own World, recovery and agent; torch's global RNG is
only used to initialise a network), so a run gives the same training results with and without a curve.
Through the ROS graph (path "ros") the run is sim_bridge.experiment.train's processes run; the agent
node saves its checkpoint only at the end, so the curve has its final point only.
"""
import math
import socket
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from qpicar_ros.core.crash_stats import Summary
from sim_bridge.experiment.outcome import run_summary
from sim_bridge.experiment.run import train
from sim_bridge.experiment.specs import checkpoint_name, node_overrides
from sim_bridge.sweep.grid import Configuration, SweepSpec

# A greedy drive stops at its first crash; it checks every this many simulated seconds.
EVAL_CHUNK_S = 10.0


def execute(task: dict) -> dict:
    """Train task['configuration'] on task['seed'] in task['run_dir'] (emptied first); return its record."""
    spec = SweepSpec.from_dict(task["sweep"])
    config = Configuration(**task["configuration"])
    seed = int(task["seed"])
    run_dir = Path(task["run_dir"])
    run_spec = config.spec(seed)
    if run_spec.agent.get("algorithm") == "dqn":
        import torch

        # One thread per run: parallel runs do not fight over cores, and sums come in one order everywhere.
        torch.set_num_threads(1)
    started = time.monotonic()
    if spec.path == "headless":
        summary, sim_time, curve, eval_wall = _train_headless(spec, config, run_spec, run_dir)
    else:
        outcome = train(run_spec, run_dir, "ros", extra_overrides=config.node_extra())
        summary, sim_time = outcome.summary, outcome.sim_time
        eval_started = time.monotonic()
        curve = [_curve_point(spec, config, run_spec, outcome.checkpoint, config.minutes)]
        eval_wall = time.monotonic() - eval_started
    wall = time.monotonic() - started
    return {
        "configuration": config.name,
        "seed": seed,
        "seeds": run_spec.seeds,
        "result": _result(spec, config, summary, curve),
        "timing": {"wall_s": wall, "eval_wall_s": eval_wall, "train_wall_s": wall - eval_wall,
                   "sim_s": sim_time, "host": socket.gethostname()},
    }


def _train_headless(spec: SweepSpec, config: Configuration, run_spec, run_dir: Path):
    from sim_bridge.headless import HeadlessRun

    run = HeadlessRun(node_overrides(run_spec, run_dir, config.node_extra()))
    t_end = config.minutes * 60.0
    every = spec.curve_every_min * 60.0
    # Curve points at 0, K, 2K, ... and the end of training.
    points = [k * every for k in range(int(t_end // every) + 1)] if every > 0 else []
    if not points or points[-1] < t_end - 1e-9:
        points.append(t_end)
    curve, eval_wall = [], 0.0
    with tempfile.TemporaryDirectory(prefix="curve-", dir=run_dir) as tmp:
        policy = Path(tmp) / checkpoint_name(run_spec)
        for t in points:
            run.run_until(t)
            started = time.monotonic()
            run.agent.save(policy, overwrite=True)  # learn_pending() inside: nothing is pending between ticks
            curve.append(_curve_point(spec, config, run_spec, policy, t / 60.0))
            eval_wall += time.monotonic() - started
    run.close()
    summary = run_summary(run_dir / "crash_log.csv", t_end)
    return summary, run.sim_time, curve, eval_wall


def _curve_point(spec: SweepSpec, config: Configuration, run_spec, policy: Path, minute: float) -> dict:
    """Greedy drives of `policy` on the evaluation seeds: simulated s to the first crash (or eval_minutes)."""
    from sim_bridge.headless import HeadlessRun

    t_end = spec.eval_minutes * 60.0
    drives = []
    for i in range(spec.eval_runs):
        eval_spec = replace(run_spec, seed=spec.eval_seed + 10 * i, minutes=spec.eval_minutes, learn=False,
                            checkpoint_in=str(policy))
        with tempfile.TemporaryDirectory(prefix="greedy-", dir=policy.parent) as tmp:
            run = HeadlessRun(node_overrides(eval_spec, Path(tmp), config.node_extra()))
            t = 0.0
            while t < t_end and run.crashes == 0:
                t = min(t + EVAL_CHUNK_S, t_end)
                run.run_until(t)
            run.close()
            summary = run_summary(Path(tmp) / "crash_log.csv", run.sim_time)
        drives.append(summary.crash_times[0] if summary.crashes else t_end)
    return {"minute": minute, "crash_free_s": drives, "competent": all(d >= t_end for d in drives)}


def _result(spec: SweepSpec, config: Configuration, summary: Summary, curve: list[dict]) -> dict:
    """Every number of the run that the statistics use: the same wherever and with whatever it ran."""
    competent = next((p["minute"] for p in curve if p["competent"]), None)
    return {
        "minutes": config.minutes,
        "mean_duration_s": None if math.isnan(summary.mean_duration) else summary.mean_duration,
        "crashes": summary.crashes,
        "uncounted_time_s": summary.uncounted_time,
        "training_time_per_crash_s": summary.training_time / summary.crashes if summary.crashes else None,
        "final_greedy_crash_free_s": sum(curve[-1]["crash_free_s"]) / len(curve[-1]["crash_free_s"]),
        "competence_min": competent,
        "curve": curve,
        "crash_times_s": list(summary.crash_times),
        "durations_s": list(summary.durations),
    }
