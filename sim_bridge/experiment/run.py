"""Train each row, evaluate it greedily, write the results folder (msg_notes/experiment.md).

Progress goes to the caller's callbacks (the CLI prints it); the results folder's tables, JSON and
figures come from qpicar_ros.results_report, which knows nothing of the simulator or ROS.
"""
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from qpicar_ros.atomic_io import atomic_write_bytes
from qpicar_ros.results_report import write_figures, write_results
from sim_bridge.experiment.headless_runs import train_headless
from sim_bridge.experiment.outcome import EvalOutcome, RunOutcome, RunProgress, run_summary
from sim_bridge.experiment.ros_runs import train_ros
from sim_bridge.experiment.specs import PATHS, RunSpec, node_overrides


def train(spec: RunSpec, run_dir: Path, path: str = "ros", progress: Callable[[RunProgress], None] | None = None,
          extra_overrides: dict[str, dict] | None = None) -> RunOutcome:
    """Run one row to `spec.minutes` simulated minutes through the ROS graph or headless
    (`extra_overrides`: node parameters beyond the row's, see node_overrides)."""
    if path not in PATHS:
        raise ValueError(f"path must be one of {PATHS}, got {path!r}")
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    overrides = node_overrides(spec, run_dir, extra_overrides)
    label, total_s, started = spec.label if spec.learn else f"eval {spec.name}", spec.minutes * 60.0, time.monotonic()

    def report(sim_time: float, crashes: int, mean_duration: float, final: bool = False) -> None:
        progress(RunProgress(label, total_s, sim_time, crashes, mean_duration, time.monotonic() - started, final))

    lockstep = {}
    if path == "headless":
        sim_time, wall_time, peaks_kb = train_headless(spec, overrides, report if progress else None)
    else:
        sim_time, wall_time, peaks_kb, lockstep = train_ros(spec, overrides, report if progress else None,
                                                            single=path == "ros-single")
    summary = run_summary(run_dir / "crash_log.csv", total_s)
    if progress is not None:
        report(sim_time, summary.crashes, summary.mean_duration, final=True)
    return RunOutcome(spec, path, run_dir, sim_time, wall_time, max(peaks_kb.values()) / 1024.0,
                      sum(peaks_kb.values()) / 1024.0, summary, lockstep)


def evaluate(trained: RunOutcome, runs: int, minutes: float, seed: int, path: str = "headless") -> EvalOutcome:
    """Greedy runs (learn=false) of a trained policy from fixed seeds: crashes and crash-free time per run."""
    t_end = minutes * 60.0
    crashes, first_crash = [], []
    started = time.monotonic()
    for i in range(runs):
        spec = replace(trained.spec, name=f"{trained.spec.name}_eval{i}", minutes=minutes, seed=seed + 10 * i,
                       learn=False, checkpoint_in=str(trained.checkpoint))
        outcome = train(spec, trained.run_dir / "eval" / f"run{i:02d}", path)
        crashes.append(outcome.summary.crashes)
        first_crash.append(outcome.summary.crash_times[0] if outcome.summary.crashes else t_end)
    return EvalOutcome(trained.spec.name, trained.spec.label, runs, minutes, crashes, first_crash,
                       time.monotonic() - started)


@dataclass
class ExperimentResult:
    out_dir: Path
    table: str
    outcomes: list[RunOutcome]
    evals: list[EvalOutcome]


def run_experiment(specs: list[RunSpec], out_dir: Path, command: str, path: str = "ros",
                   eval_runs: int = 10, eval_minutes: float = 10.0, eval_seed: int = 1000,
                   eval_path: str = "headless", figures: bool = True,
                   progress: Callable[[RunProgress], None] | None = None,
                   on_row: Callable[[RunOutcome], None] | None = None,
                   on_eval: Callable[[EvalOutcome], None] | None = None) -> ExperimentResult:
    """Train every row, evaluate every trained policy, write the results folder.

    progress: each training run's RunProgress, often (the caller throttles); on_row: each trained row;
    on_eval: each policy's greedy evaluation.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir} exists and is not empty: results are never overwritten")
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    atomic_write_bytes(out_dir / "command.txt", (command + "\n").encode())
    outcomes, evals = [], []
    for spec in specs:
        outcomes.append(train(spec, out_dir / spec.name, path, progress))
        if on_row is not None:
            on_row(outcomes[-1])
    for outcome in outcomes if eval_runs > 0 else []:
        evals.append(evaluate(outcome, eval_runs, eval_minutes, eval_seed, eval_path))
        if on_eval is not None:
            on_eval(evals[-1])
    figure_paths = write_figures(out_dir, {o.spec.label: o.summary for o in outcomes}) if figures else []
    table_path = write_results(out_dir, command, [o.record(out_dir) for o in outcomes],
                               [e.record(eval_path) for e in evals], figure_paths, time.monotonic() - started)
    return ExperimentResult(out_dir, table_path.read_text(), outcomes, evals)
