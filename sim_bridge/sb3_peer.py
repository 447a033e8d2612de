"""Optional peer row: Stable-Baselines3's DQN trained on QPiCarEnv (needs `pip install stable-baselines3`).

    result = train_sb3_dqn(sim_seconds=75 * 60, seed=0, crash_log=Path("sb3_dqn.csv"))
    summarize(result.session)                    # Table 1's metrics, as for every other row
    evaluate(result.model, runs=10, seconds=600)  # greedy: crash-free time and crashes of each run

Training runs on the environment's simulated clock (recoveries included, as in the experiment) until it reaches
`sim_seconds`; every crash goes to the crash log in this project's CSV format, so `qpicar report` reads it.
The hyperparameters are SB3's DQN with the changes below, chosen for a run of tens of thousands of steps
rather than millions (msg_notes/report.md); they are not tuned for this task.
"""
import math
from dataclasses import dataclass, field
from pathlib import Path

from qpicar_ros.core.crash_stats import Session
from qpicar_ros.core.crashlog import CrashLogWriter
from sim_bridge.gym_env import QPiCarEnv

SB3_DQN_DEFAULTS = {
    "learning_rate": 1e-3,
    "buffer_size": 50_000,
    "learning_starts": 1_000,
    "batch_size": 64,
    "gamma": 0.9,
    "train_freq": 4,
    "target_update_interval": 500,
    "exploration_fraction": 0.2,
    "exploration_final_eps": 0.02,
    "policy_kwargs": {"net_arch": [64, 64]},
}
REWARD_SCALE = 0.01  # the agent parameter `reward` (default report_text) scaled as the agent node does by default


def _sb3():
    try:
        import stable_baselines3
    except ImportError as err:
        raise ImportError("the SB3 peer row needs Stable-Baselines3: .venv/bin/pip install stable-baselines3") from err
    return stable_baselines3


@dataclass
class Sb3Result:
    model: object  # stable_baselines3.DQN
    session: Session
    steps: int  # agent steps (one per driving control period)
    hyperparameters: dict = field(default_factory=dict)


def train_sb3_dqn(sim_seconds: float, seed: int = 0, observation: str = "levels", crash_log: Path | None = None,
                  **overrides) -> Sb3Result:
    """Train SB3's DQN until the environment's clock reaches `sim_seconds`; every crash is logged."""
    sb3 = _sb3()
    from stable_baselines3.common.callbacks import BaseCallback

    env = QPiCarEnv(observation=observation, reward_scale=REWARD_SCALE)
    writer = CrashLogWriter(crash_log) if crash_log is not None else None
    durations, crash_times = [], []

    class CrashRecorder(BaseCallback):
        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done and "crash_free_duration" in info:
                    durations.append(info["crash_free_duration"])
                    crash_times.append(info["time"])
                    if writer is not None:
                        writer.append(info["time"] - info["crash_free_duration"], info["time"])
            return env.result.time < sim_seconds  # False stops training

    hyperparameters = {**SB3_DQN_DEFAULTS, **overrides}
    model = sb3.DQN("MlpPolicy", env, seed=seed, verbose=0, **hyperparameters)
    # SB3 stops at total_timesteps or when the callback says so: the clock is the real limit.
    max_steps = math.ceil(sim_seconds / env.world.config.control_period) + 1
    model.learn(total_timesteps=max_steps, callback=CrashRecorder())
    training_time = min(env.result.time, sim_seconds)
    session = Session("sb3_dqn#1", durations, crash_times, training_time)
    return Sb3Result(model, session, int(model.num_timesteps), hyperparameters)


def evaluate(model, runs: int = 10, seconds: float = 600.0, seed: int = 1000,
             observation: str = "levels") -> list[Session]:
    """Greedy runs of `seconds` simulated time each from seeded random poses, one Session per run."""
    sessions = []
    for run in range(runs):
        env = QPiCarEnv(observation=observation, time_limit=seconds)
        obs, info = env.reset(seed=seed + run)
        durations, crash_times = [], []
        while info["time"] < seconds - 1e-9:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            if terminated:
                durations.append(info["crash_free_duration"])
                crash_times.append(info["time"])
                obs, info = env.reset()
            elif truncated:
                break
        sessions.append(Session(f"sb3_eval#{run + 1}", durations, crash_times, min(info["time"], seconds)))
    return sessions


def main(argv=None) -> None:
    import argparse
    import time

    from qpicar_ros.core.crash_stats import summarize

    parser = argparse.ArgumentParser(description="Train SB3's DQN on QPiCarEnv, then evaluate it greedily.")
    parser.add_argument("--minutes", type=float, default=75.0, help="simulated training minutes (default 75)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--observation", choices=("levels", "ranges"), default="levels")
    parser.add_argument("--crash-log", type=Path, help="append every training crash to this CSV crash log")
    parser.add_argument("--runs", type=int, default=10, help="greedy evaluation runs (default 10)")
    parser.add_argument("--eval-minutes", type=float, default=10.0, help="simulated minutes per run (default 10)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    result = train_sb3_dqn(args.minutes * 60, seed=args.seed, observation=args.observation, crash_log=args.crash_log)
    wall = time.perf_counter() - start
    s = summarize(result.session)
    print(f"training: {args.minutes:g} simulated min, {result.steps} steps, {s.crashes} crashes, mean crash-free "
          f"{s.mean_duration:.2f} s, {s.uncounted_time:.0f} s after the last crash, {wall:.1f} s wall")
    print(f"crashes per 10 min: {' '.join(map(str, s.crashes_per_window(600.0)))}")
    runs = evaluate(result.model, runs=args.runs, seconds=args.eval_minutes * 60, seed=1000,
                    observation=args.observation)
    clean = sum(not run.crash_times for run in runs)
    print(f"greedy evaluation: {clean} of {len(runs)} runs of {args.eval_minutes:g} simulated min without a crash; "
          f"crashes per run: {' '.join(str(len(run.crash_times)) for run in runs)}")


if __name__ == "__main__":
    main()
