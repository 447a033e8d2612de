"""Greedy evaluation of a policy in the headless sim graph (`qpicar evaluate`; msg_notes/evaluate.md).

    agent = policy_overrides("reactive")                 # or a checkpoint path
    run = drive(agent, seed=100, seconds=600.0)          # {"seed", "crashes", "duration_s", "forward_share", ...}
    result = evaluate("reactive", seeds=range(100, 110), minutes=10.0, workers=2)

A drive is one HeadlessRun (the nodes' own tick path: sonar inputs, crash rule, recovery, agent core) with
learn=false, from the same node parameters and seeds as a greedy run of the experiment
(sim_bridge.experiment.specs.node_overrides: sim seed s, recovery s + 1, agent s + 2), on a copy of the checkpoint;
drive_ros is the same run through the ROS graph, every node its own process.

Seconds per crash is the drive's simulated time over its crashes; a drive without a crash counts as one crash at
its end (a lower bound), so every drive has a finite value and the mean over seeds can only understate a policy
that never crashes. The same holds for the crash-free time (the mean crash-free duration of the drive's crashed
episodes; the whole drive when none crashed).
"""
import math
import tempfile
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from qpicar_ros.learning.agent_config import ARCHITECTURE
from qpicar_ros.learning.baselines import BASELINES

# Which agent parameters rebuild a checkpoint's learner (AgentCore.load refuses another network shape).
_ALGORITHM_OF = {"qtable": "qlearning", "dqn": "dqn", "policy": "cem"}
_KEPT_HYPERPARAMETERS = {*(k for fields in ARCHITECTURE.values() for k in fields), "reward"}


def policy_overrides(policy: str) -> dict:
    """The agent parameters that drive `policy`: a baseline name, or the path of a checkpoint of any learner."""
    if policy in BASELINES:
        return {"policy": policy}
    from qpicar_ros.learning import checkpoint

    path = Path(policy)
    # CheckpointError: not a checkpoint (the message names the file); a DQN's file is read without torch
    metadata, _ = checkpoint.load(path, tensors=False)
    saved = metadata.get("hyperparameters", {})
    kept = {k: (tuple(v) if isinstance(v, list) else v) for k, v in saved.items() if k in _KEPT_HYPERPARAMETERS}
    return {**kept, "algorithm": _ALGORITHM_OF[metadata["kind"]], "checkpoint": str(path)}


def discounted_returns(trace: list[tuple[float, bool]], gamma: float) -> float:
    """The mean over a drive's decisions of the discounted return from each, sum_k gamma^k r_t+k up to the
    episode's crash (terminal) or the drive's end; trace: (reward, crash) of every transition in order."""
    if not trace:
        return math.nan
    total, following = 0.0, 0.0
    for reward, crash in reversed(trace):
        following = reward + (0.0 if crash else gamma * following)
        total += following
    return total / len(trace)


def drive(agent: Mapping, seed: int, seconds: float, sim: Mapping | None = None, weights=None,
          returns: Iterable[tuple[str, float]] = ()) -> dict:
    """One greedy drive of `seconds` simulated seconds on sim seed `seed` (agent: policy_overrides' parameters;
    sim: sim parameter overrides, e.g. a stress case; weights: a cem policy's weights in place of its file's;
    returns: (reward name, discount) pairs whose mean discounted return to report, under "returns")."""
    from sim_bridge.experiment.specs import node_overrides
    from sim_bridge.headless import HeadlessRun

    cpu = time.process_time()
    with tempfile.TemporaryDirectory(prefix="qpicar-eval-") as tmp:
        run = HeadlessRun(node_overrides(_spec(agent, seed, seconds), Path(tmp), {"sim": dict(sim or {})}))
        if weights is not None:
            run.agent.learner.search.mean = weights
        trace = []
        run.agent.on_transition = lambda rewards, crash: trace.append((rewards, crash))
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
        "returns": {f"{name}@{gamma:g}": discounted_returns([(r[name], c) for r, c in trace], gamma)
                    for name, gamma in returns},
        "cpu_s": time.process_time() - cpu,
    }


def drive_ros(agent: Mapping, seed: int, seconds: float, sim: Mapping | None = None) -> dict:
    """drive()'s run through the ROS graph (sim, discretiser, recovery, agent: each its own process)."""
    from sim_bridge.experiment.run import train

    with tempfile.TemporaryDirectory(prefix="qpicar-eval-") as tmp:
        outcome = train(_spec(agent, seed, seconds), Path(tmp), "ros", extra_overrides={"sim": dict(sim or {})})
    crashes = outcome.summary.crashes
    return {"seed": seed, "crashes": crashes, "duration_s": seconds,
            "forward_share": outcome.metrics["forward_share"], "seconds_per_crash": seconds / max(crashes, 1),
            "crash_free_s": outcome.summary.mean_duration if crashes else seconds,
            "reward_per_step": {}, "returns": {}, "wall_s": outcome.wall_time,
            # ticks the sim advanced without the agent's command (a busy machine): where the two paths part
            "lockstep": dict(outcome.lockstep)}


def _spec(agent: Mapping, seed: int, seconds: float):
    from sim_bridge.experiment.specs import RunSpec

    agent = dict(agent)
    return RunSpec("eval", "greedy evaluation", seconds / 60.0, agent, seed, learn=False,
                   checkpoint_in=agent.pop("checkpoint", None))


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
    # here: scipy's import (~1.4 s) is the parent's alone, not every drive worker's
    from sim_bridge.reports import stats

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
             workers: int = 2, returns: Iterable[tuple[str, float]] = (), path: str = "headless") -> dict:
    """Greedy drives of `policy` on every seed, headless (in parallel) or through the ROS graph (one graph at a
    time); {"policy", "minutes", "sim", "path", "runs": [...], "summary": {...}}."""
    agent, returns, sim = policy_overrides(policy), tuple(returns), dict(sim or {})
    if path == "ros":
        runs = [drive_ros(agent, int(s), minutes * 60.0, sim) for s in seeds]
    else:
        runs = drives([(agent, int(s), minutes * 60.0, sim, None, returns) for s in seeds], workers)
    result = {"policy": policy, "minutes": minutes, "sim": sim, "path": path, "runs": runs, "summary": summary(runs)}
    for key in runs[0]["returns"] if runs else ():
        from sim_bridge.reports import stats

        result["summary"][f"return:{key}"] = stats.estimate([r["returns"][key] for r in runs]).as_dict()
    return result

