"""What a run reports: progress while it runs, its outcome when it ends, and both as results.json records."""
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from qpicar_ros.core.crash_stats import Summary, session_from_crash_rows, summarize
from qpicar_ros.core.crashlog import read_crash_log
from sim_bridge.experiment.specs import RunSpec, checkpoint_name
from sim_bridge.reports.driving_metrics import DrivingLog


@dataclass(frozen=True)
class RunProgress:
    """One progress report of a run, handed to the caller's callback (the CLI draws it as a status line)."""

    label: str  # the row's label, or "eval <row>"
    total_s: float  # simulated s the run goes to
    sim_time: float  # simulated s so far
    crashes: int
    mean_duration: float  # mean crash-free duration so far (s), NaN before the first crash
    wall_s: float  # wall s since the run started
    final: bool = False  # the last report of the run, with the counted window's numbers


@dataclass
class RunOutcome:
    spec: RunSpec
    path: str  # "ros", "ros-single" or "headless"
    run_dir: Path
    sim_time: float  # s simulated
    wall_time: float  # s, start of the graph (or loop) to its end
    peak_rss_mb: float  # peak resident memory of the run's largest process (see msg_notes/experiment.md)
    graph_rss_mb: float  # the peaks of all of the run's processes added up
    summary: Summary = field(repr=False)
    lockstep: dict = field(default_factory=dict)  # ROS paths: the sim's ticks, timeout_ticks, stale_commands
    driving: DrivingLog | None = field(default=None, repr=False)  # poses, driving actions, crash points
    metrics: dict | None = None  # DrivingLog.record: forward share, laps, coverage, wall distance, rewards per step
    profile: str | None = None  # the simulator profile it ran on (the World config's `profile`)
    world_config: object = field(default=None, repr=False)  # sim_bridge.world.WorldConfig of the run

    @property
    def crash_log(self) -> Path:
        return self.run_dir / "crash_log.csv"

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / checkpoint_name(self.spec)

    @property
    def speedup(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.nan

    def record(self, out_dir: Path) -> dict:
        """The run in results.json (sim_bridge/reports/results_report.py renders its tables from these)."""
        s = self.summary
        return {"name": self.spec.name, "label": self.spec.label, "path": self.path, "seeds": self.spec.seeds,
                "agent": self.spec.agent, "minutes": self.spec.minutes, "sim_time_s": self.sim_time,
                "wall_time_s": self.wall_time, "speedup": self.speedup, "peak_rss_mb": self.peak_rss_mb,
                "graph_rss_mb": self.graph_rss_mb, "lockstep": self.lockstep,
                "mean_duration_s": s.mean_duration, "crashes": s.crashes, "training_time_s": s.training_time,
                "uncounted_time_s": s.uncounted_time, "profile": self.profile,
                "driving": self.metrics,
                "crash_log": str(self.crash_log.relative_to(out_dir)),
                "checkpoint": str(self.checkpoint.relative_to(out_dir))}


@dataclass
class EvalOutcome:
    name: str
    label: str
    runs: int
    minutes: float
    crashes: list[int]  # per run
    first_crash: list[float]  # per run: simulated s to the first crash, or the run length if none
    wall_time: float
    driving: list[dict] = field(default_factory=list)  # per run: DrivingLog.record
    profile: str | None = None  # the simulator profile of the runs (their World config's `profile`)
    baseline: bool = False  # a fixed policy of qpicar_ros.learning.baselines, not a trained learner
    pictures: dict = field(default_factory=dict)  # {"trajectory": path, "animation": path} of run 0 (out-relative)

    @property
    def clean_runs(self) -> int:
        return sum(1 for c in self.crashes if c == 0)

    def mean_driving(self) -> dict:
        """Each driving metric's mean over the runs (NaN where no run has it)."""
        keys = dict.fromkeys(k for d in self.driving for k in d)
        return {k: _mean([d.get(k, math.nan) for d in self.driving]) for k in keys}

    def record(self, path: str) -> dict:
        return {**asdict(self), "clean_runs": self.clean_runs, "path": path, "driving_mean": self.mean_driving()}


def _mean(values: list[float]) -> float:
    values = [v for v in values if not math.isnan(v)]
    return sum(values) / len(values) if values else math.nan


def run_summary(crash_log: Path, t_end: float) -> Summary:
    """Table 1's metrics over the episodes that ended by `t_end` (simulated s).

    A ROS run is stopped a few ticks after its clock reaches t_end; the rows
    written after that are left out, so both paths count the same window.
    """
    rows = [row for row in read_crash_log(crash_log) if row.end_time <= t_end] if crash_log.exists() else []
    # The sim clock starts at 0 and ran to t_end: the driving after the last crash is training time too
    # (the figures' windows and the uncounted time below need it).
    return summarize(session_from_crash_rows(crash_log.name, rows, start_time=0.0, end_time=t_end))
