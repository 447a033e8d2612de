"""Greedy evaluation of a policy in the headless sim graph (`qpicar evaluate`; msg_notes/evaluate.md).

    agent = policy_overrides("reactive")                 # or a checkpoint path
    run = drive(agent, seed=100, seconds=600.0)          # {"seed", "crashes", "duration_s", "forward_share", ...}
    result = evaluate("reactive", seeds=range(100, 110), minutes=10.0, workers=2)

A drive is one HeadlessRun (the nodes' own tick path: sonar inputs, crash rule, recovery, agent core) with
learn=false, so a checkpoint is only read, never written. Seconds per crash is the drive's simulated time over its
crashes; a drive without a crash counts as one crash at its end (a lower bound), so every drive has a finite value
and the mean over seeds can only understate a policy that never crashes. The same holds for the crash-free time
(the mean crash-free duration of the drive's crashed episodes; the whole drive when none crashed).
"""
import math
import tempfile
from collections.abc import Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from qpicar_ros import stats
from qpicar_ros.learning.baselines import BASELINES

# Which agent parameters rebuild a checkpoint's learner (AgentCore.load refuses another network shape).
_ALGORITHM_OF = {"qtable": "qlearning", "dqn": "dqn", "policy": "cem"}
_KEPT_HYPERPARAMETERS = ("dqn_mode", "activation", "hidden", "input", "reward")


def policy_overrides(policy: str) -> dict:
    """The agent parameters that drive `policy`: a baseline name, or the path of a checkpoint of any learner."""
    if policy in BASELINES:
        return {"policy": policy}
    from qpicar_ros.learning import checkpoint

    path = Path(policy)
    metadata, _ = checkpoint.load(path)  # CheckpointError: not a checkpoint (the message names the file)
    saved = metadata.get("hyperparameters", {})
    kept = {k: (tuple(v) if isinstance(v, list) else v) for k, v in saved.items() if k in _KEPT_HYPERPARAMETERS}
    return {**kept, "algorithm": _ALGORITHM_OF[metadata["kind"]], "checkpoint": str(path)}


def drive(agent: Mapping, seed: int, seconds: float, sim: Mapping | None = None, weights=None) -> dict:
    """One greedy drive of `seconds` simulated seconds on sim seed `seed` (agent: policy_overrides' parameters;
    sim: sim parameter overrides, e.g. a stress case; weights: a cem policy's weights in place of its file's)."""
    from sim_bridge.headless import HeadlessRun

    with tempfile.TemporaryDirectory(prefix="qpicar-eval-") as tmp:
        agent = {"checkpoint": str(Path(tmp) / "untrained.npz"), **agent, "learn": False, "seed": seed}
        run = HeadlessRun({"sim": {**(sim or {}), "seed": seed},
                           "recovery": {"seed": seed, "crash_log": str(Path(tmp) / "crash_log.csv")},
                           "agent": agent})
        if weights is not None:
            run.agent.learner.search.mean = weights
        run.run_until(seconds)
    crashes, duration = run.crashes, run.sim_time
    actions = run.log.actions
    return {
        "seed": seed,
        "crashes": crashes,
        "duration_s": duration,
        "forward_share": sum(a == 1 for a in actions) / len(actions) if actions else math.nan,
        "seconds_per_crash": duration / max(crashes, 1),
        "crash_free_s": run.mean_duration if crashes else duration,
        "reward_per_step": run.agent.reward_per_step(),
    }


def _drive(args) -> dict:
    return drive(*args)


def drives(jobs: list[tuple], workers: int) -> list[dict]:
    """drive(*job) for every job, on `workers` processes (1: in this process), in the jobs' order."""
    if workers <= 1 or len(jobs) <= 1:
        return [drive(*job) for job in jobs]
    # spawn: the parent may hold threads (torch, ROS); a forked child would inherit their locks.
    with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=get_context("spawn")) as pool:
        return list(pool.map(_drive, jobs))


def summary(runs: list[dict]) -> dict:
    """Mean and 95 % bootstrap interval over the runs of each per-drive metric, and the totals."""
    def over(key):
        return stats.estimate([r[key] for r in runs]).as_dict()

    return {
        "seeds": len(runs),
        "seconds_per_crash": over("seconds_per_crash"),
        "crash_free_s": over("crash_free_s"),
        "forward_share": over("forward_share"),
        "crashes": over("crashes"),
        "total_crashes": sum(r["crashes"] for r in runs),
        "total_s": sum(r["duration_s"] for r in runs),
    }


def evaluate(policy: str, seeds: Iterable[int], minutes: float, sim: Mapping | None = None,
             workers: int = 2) -> dict:
    """Greedy drives of `policy` on every seed; {"policy", "minutes", "sim", "runs": [...], "summary": {...}}."""
    agent = policy_overrides(policy)
    runs = drives([(agent, int(s), minutes * 60.0, dict(sim or {})) for s in seeds], workers)
    return {"policy": policy, "minutes": minutes, "sim": dict(sim or {}), "runs": runs, "summary": summary(runs)}

