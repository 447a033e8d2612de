"""Train each row, evaluate it greedily, write the results folder (msg_notes/experiment.md).

Progress goes to the caller's callbacks (the CLI prints it); the results folder's tables, JSON and
figures come from sim_bridge.reports.results_report, which knows nothing of the simulator or ROS.
"""
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from qpicar_ros.learning.agent import LEARNER
from sim_bridge.experiment.headless_runs import train_headless
from sim_bridge.experiment.outcome import EvalOutcome, RunOutcome, RunProgress, run_summary
from sim_bridge.experiment.ros_runs import train_ros
from sim_bridge.experiment.specs import PATHS, RunSpec, baseline_specs, node_overrides
from sim_bridge.headless import GraphConfig
from sim_bridge.reports.results_report import write_figures, write_results

# The animation shows the first 40 simulated s of evaluation run 0 at 10x (a frame per simulated second): a GIF
# frame costs 0.1-0.2 s to draw, so a whole 10-minute run at 4 Hz would cost minutes per policy (and --quick, 7
# policies, must stay within about 3 minutes).
ANIMATION_S = 40.0
ANIMATION_FRAMES = 40
ANIMATION_FPS = 10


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
        sim_time, wall_time, peaks_kb, driving = train_headless(spec, overrides, report if progress else None)
    else:
        sim_time, wall_time, peaks_kb, lockstep, driving = train_ros(spec, overrides, report if progress else None,
                                                                     single=path == "ros-single")
    summary = run_summary(run_dir / "crash_log.csv", total_s)
    if progress is not None:
        report(sim_time, summary.crashes, summary.mean_duration, final=True)
    world = GraphConfig.of(overrides).sim.world
    return RunOutcome(spec, path, run_dir, sim_time, wall_time, max(peaks_kb.values()) / 1024.0,
                      sum(peaks_kb.values()) / 1024.0, summary, lockstep, driving,
                      driving.record(world.arena_radius, total_s), world.profile, world)


def profile_of(extra_overrides: dict[str, dict] | None) -> str | None:
    return (extra_overrides or {}).get("sim", {}).get("profile")


def evaluate(trained: RunOutcome, runs: int, minutes: float, seed: int, path: str = "headless",
             extra_overrides: dict[str, dict] | None = None, out_dir: Path | None = None) -> EvalOutcome:
    """Greedy runs (learn=false) of a trained policy from fixed seeds: crashes and crash-free time per run."""
    return evaluate_policy(trained.spec, trained.run_dir, runs, minutes, seed, path, str(trained.checkpoint),
                           extra_overrides, out_dir)


def evaluate_policy(spec: RunSpec, run_dir: Path, runs: int, minutes: float, seed: int, path: str = "headless",
                    checkpoint: str | None = None, extra_overrides: dict[str, dict] | None = None,
                    out_dir: Path | None = None) -> EvalOutcome:
    """Greedy runs (learn=false) of a policy from fixed seeds: a trained learner (`checkpoint`) or a baseline
    (spec.agent["policy"]); the same runs, seeds, lengths, crash rule and recovery for both. With `out_dir`,
    run 0's trajectory figure and animation go to <out_dir>/figures/ (their paths relative to out_dir)."""
    t_end = minutes * 60.0
    crashes, first_crash, driving = [], [], []
    pictures, profile = {}, profile_of(extra_overrides)
    started = time.monotonic()
    for i in range(runs):
        run_spec = replace(spec, name=f"{spec.name}_eval{i}", minutes=minutes, seed=seed + 10 * i, learn=False,
                           checkpoint_in=checkpoint)
        outcome = train(run_spec, Path(run_dir) / "eval" / f"run{i:02d}", path, extra_overrides=extra_overrides)
        crashes.append(outcome.summary.crashes)
        first_crash.append(outcome.summary.crash_times[0] if outcome.summary.crashes else t_end)
        driving.append(outcome.metrics)
        profile = outcome.profile
        if i == 0 and out_dir is not None:
            pictures = draw_run(outcome, Path(out_dir), f"{spec.name}{_suffix(extra_overrides)}",
                                f"{spec.label}, greedy, seed {run_spec.seed}")
    return EvalOutcome(spec.name, spec.label, runs, minutes, crashes, first_crash, time.monotonic() - started,
                       driving, profile, spec.agent.get("policy", LEARNER) != LEARNER, pictures)


def curves_dir(tensorboard: Path, spec: RunSpec, profile: str | None) -> Path:
    """A training run's folder of per-episode scalars (the agent's tensorboard_dir) under run_experiment's
    `tensorboard`: <tensorboard>/<row>[_<profile>]_seed<the row's seed>."""
    return Path(tensorboard) / f"{spec.name}{f'_{profile}' if profile else ''}_seed{spec.seed}"


def with_curves(extra: dict | None, tensorboard: Path | None, spec: RunSpec, profile: str | None) -> dict | None:
    """`extra` plus the agent's tensorboard_dir for this training run (curves_dir), if curves are asked for."""
    if tensorboard is None:
        return extra
    agent = {**(extra or {}).get("agent", {}), "tensorboard_dir": str(curves_dir(tensorboard, spec, profile))}
    return {**(extra or {}), "agent": agent}


def refuse_used_curves_dirs(tensorboard: Path | None, specs: list[RunSpec], profiles: tuple[str, ...]) -> None:
    """FileExistsError for a run folder that holds events already: two runs in one would draw as one zigzag curve."""
    dirs = [curves_dir(tensorboard, spec, p) for p in profiles or (None,) for spec in specs] if tensorboard else []
    taken = [str(d) for d in dirs if d.exists() and any(d.iterdir())]
    if taken:
        raise FileExistsError(f"TensorBoard run folder(s) {', '.join(taken)} exist and are not empty: choose another "
                              "--tensorboard folder")


def _suffix(extra_overrides) -> str:
    profile = profile_of(extra_overrides)
    return f"_{profile}" if profile else ""


def draw_run(outcome: RunOutcome, out_dir: Path, stem: str, title: str) -> dict:
    """A run's trajectory figure and animation in <out_dir>/figures/ (sim_bridge.reports.trajectory_plots, the arena of
    the run's World config: sim_bridge.run_trace.arena_of); {"trajectory": path, "animation": path} relative to
    out_dir. The poses are the World's (headless) or sim/odom's (ROS), the crash points the crash rule's."""
    from sim_bridge.reports.trajectory_plots import write_trajectory_animation, write_trajectory_figure
    from sim_bridge.run_trace import arena_of

    log = outcome.driving
    if not log.poses:
        return {}
    world = outcome.world_config
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    arena = arena_of(world)
    figure = write_trajectory_figure(fig_dir / f"trajectory_{stem}.png", log.poses, arena, log.crashes, title)
    start = log.poses[0][0]
    shown = [p for p in log.poses if p[0] <= start + ANIMATION_S]
    animation = write_trajectory_animation(fig_dir / f"run_{stem}.gif", shown, arena,
                                           [c for c in log.crashes if c[0] <= start + ANIMATION_S],
                                           fps=ANIMATION_FPS, max_frames=ANIMATION_FRAMES,
                                           car_size=(world.car_length, world.car_width))
    return {"trajectory": str(figure.relative_to(out_dir)), "animation": str(animation.relative_to(out_dir))}


def sb3_note() -> str:
    """Why the greedy-evaluation table has no Stable-Baselines3 row."""
    import importlib.util

    if importlib.util.find_spec("stable_baselines3") is None:
        return ("SB3 peer row: skipped, stable_baselines3 is not installed (`pip install stable-baselines3`; "
                "sim_bridge/sb3_peer.py trains and evaluates it on QPiCarEnv).")
    return ("SB3 peer row: not in this table; stable_baselines3 is installed, run `python -m sim_bridge.sb3_peer` "
            "(its own training and greedy runs on QPiCarEnv, not yet wired into `qpicar experiment`).")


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
                   on_eval: Callable[[EvalOutcome], None] | None = None,
                   baselines: list[RunSpec] | None = None,
                   profiles: tuple[str, ...] = (), tensorboard: Path | None = None) -> ExperimentResult:
    """Train every row, evaluate every trained policy and every baseline, write the results folder.

    progress: each training run's RunProgress, often (the caller throttles); on_row: each trained row;
    on_eval: each policy's greedy evaluation. baselines: the fixed policies evaluated beside the learners
    (default: specs.baseline_specs()). profiles: the simulator profiles (sim parameter `profile`) the rows are
    trained and evaluated on, one pass each; () runs once on the sim's default. tensorboard: see curves_dir.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir} exists and is not empty: results are never overwritten")
    refuse_used_curves_dirs(tensorboard, specs, profiles)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    atomic_write_bytes(out_dir / "command.txt", (command + "\n").encode())
    baselines = baseline_specs() if baselines is None else baselines
    outcomes, evals = [], []
    for profile in profiles or (None,):
        extra = {"sim": {"profile": profile}} if profile else None
        rows_dir = out_dir / profile if len(profiles) > 1 else out_dir
        trained = []
        for spec in specs:
            trained.append(train(spec, rows_dir / spec.name, path, progress,
                                 extra_overrides=with_curves(extra, tensorboard, spec, profile)))
            if on_row is not None:
                on_row(trained[-1])
        outcomes += trained
        for outcome in trained if eval_runs > 0 else []:
            evals.append(evaluate(outcome, eval_runs, eval_minutes, eval_seed, eval_path, extra,
                                  out_dir if figures else None))
            if on_eval is not None:
                on_eval(evals[-1])
        for spec in baselines if eval_runs > 0 else []:
            evals.append(evaluate_policy(spec, rows_dir / spec.name, eval_runs, eval_minutes, eval_seed, eval_path,
                                         None, extra, out_dir if figures else None))
            if on_eval is not None:
                on_eval(evals[-1])
    main = [o for o in outcomes if o.profile == outcomes[0].profile] if outcomes else []  # the figures' profile
    figure_paths = write_figures(out_dir, {o.spec.label: o.summary for o in main}) if figures else []
    table_path = write_results(out_dir, command, [o.record(out_dir) for o in outcomes],
                               [e.record(eval_path) for e in evals], figure_paths, time.monotonic() - started,
                               (sb3_note(),) if eval_runs > 0 else ())
    return ExperimentResult(out_dir, table_path.read_text(), outcomes, evals)
