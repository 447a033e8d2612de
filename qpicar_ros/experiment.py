"""The report's experiment in simulation: train each row, evaluate it greedily, tabulate (msg_notes/experiment.md).

A row is a RunSpec: an algorithm's agent parameters, a training length in
simulated minutes and a seed. `train` runs it either through the ROS graph
(every node its own process, a ROS domain of its own, the sim in lockstep)
or headless (qpicar_ros.headless: the same core classes in one loop); both
write the same crash-log CSV and checkpoint into the row's folder.
"""
import json
import math
import platform
import resource
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from qpicar_ros.atomic_io import atomic_write_bytes
from qpicar_ros.crash_stats import Summary, session_from_crash_rows, summarize
from qpicar_ros.crashlog import read_crash_log

# ros: every node its own process (qpicar_ros.launcher); ros-single: the same nodes in one executor of this
# process (real DDS, deterministic callback order); headless: the core classes without ROS.
PATHS = ("ros", "ros-single", "headless")


@dataclass(frozen=True)
class ReportColumn:
    """One column of Table 1 of the report (FACTS.md): the real car, wall-clock seconds."""

    mean_duration: float  # s
    crashes: int
    minutes: float


REPORT_TABLE1 = {
    "qtable": ReportColumn(9.95, 466, 120),
    "dqn_relu": ReportColumn(24.22, 158, 75),
    "dqn_softplus": ReportColumn(26.81, 146, 75),
}


@dataclass(frozen=True)
class RunSpec:
    name: str  # folder name and key, e.g. "dqn_relu"
    label: str  # column title, e.g. "DQN (ReLU)"
    minutes: float  # simulated minutes to run
    agent: dict  # agent parameters that make this row; everything else is config/agent.yaml's default
    seed: int  # sim seed; recovery gets seed + 1, agent seed + 2
    learn: bool = True
    checkpoint_in: str | None = None  # policy to load (greedy evaluation)

    @property
    def seeds(self) -> dict[str, int]:
        return {"sim": self.seed, "recovery": self.seed + 1, "agent": self.seed + 2}


def report_specs(minutes_q: float = 120.0, minutes_dqn: float = 75.0, seed: int = 0,
                 modern: bool = True, only: tuple[str, ...] | None = None) -> list[RunSpec]:
    """The report's three rows (its hyperparameters are config/agent.yaml's defaults), plus DQN modern."""
    specs = [
        RunSpec("qtable", "Q-table", minutes_q, {"algorithm": "qlearning"}, seed),
        RunSpec("dqn_relu", "DQN (ReLU)", minutes_dqn,
                {"algorithm": "dqn", "dqn_mode": "thesis", "activation": "relu"}, seed + 100),
        RunSpec("dqn_softplus", "DQN (Softplus)", minutes_dqn,
                {"algorithm": "dqn", "dqn_mode": "thesis", "activation": "softplus"}, seed + 200),
    ]
    if modern:
        specs.append(RunSpec("dqn_modern", "DQN modern (ReLU)", minutes_dqn,
                             {"algorithm": "dqn", "dqn_mode": "modern", "activation": "relu"}, seed + 300))
    if only:
        unknown = set(only) - {s.name for s in specs}
        if unknown:
            raise ValueError(f"unknown rows {sorted(unknown)}; known: {[s.name for s in specs]}")
        specs = [s for s in specs if s.name in only]
    return specs


# The sim advances on its own only after this long without a command. Every such advance while a command
# is still on its way starts a second command chain that never ends (msg_notes/experiment.md), so the
# experiment keeps it far above any stall of a loaded machine; it also paces the graph's first tick.
LOCKSTEP_TIMEOUT = 0.5  # wall s


def checkpoint_name(spec: RunSpec) -> str:
    return "checkpoint.npz" if spec.agent.get("algorithm") == "qlearning" else "checkpoint.pt"


def node_overrides(spec: RunSpec, run_dir: Path, extra: dict[str, dict] | None = None) -> dict[str, dict]:
    """Parameters of each node of the run, beyond their config/<node>.yaml defaults: the one description
    both paths use (the ROS path hands it to the launcher, the headless path to its core classes).

    `extra` ({node: {parameter: value}}, e.g. a simulator profile from a sweep) goes under the row's own
    parameters: seeds, files and learn always come from `spec`."""
    checkpoint = run_dir / checkpoint_name(spec)
    if spec.checkpoint_in is not None and Path(spec.checkpoint_in) != checkpoint:
        # The agent loads and may autosave its checkpoint: work on a copy, never on the trained file.
        shutil.copyfile(spec.checkpoint_in, checkpoint)
    own = {
        "sim": {"mode": "lockstep", "seed": spec.seeds["sim"], "lockstep_timeout": LOCKSTEP_TIMEOUT},
        "recovery": {"seed": spec.seeds["recovery"], "crash_log": str(run_dir / "crash_log.csv")},
        "agent": {**spec.agent, "seed": spec.seeds["agent"], "learn": spec.learn, "checkpoint": str(checkpoint)},
    }
    extra = extra or {}
    return {node: {**extra.get(node, {}), **own.get(node, {})} for node in {**extra, **own}}


@dataclass
class RunOutcome:
    spec: RunSpec
    path: str  # "ros" or "headless"
    run_dir: Path
    sim_time: float  # s simulated
    wall_time: float  # s, start of the graph (or loop) to its end
    peak_rss_mb: float  # peak resident memory of the run's largest process (see msg_notes/experiment.md)
    graph_rss_mb: float  # the peaks of all of the run's processes added up
    summary: Summary = field(repr=False)
    lockstep: dict = field(default_factory=dict)  # ROS paths: the sim's ticks, timeout_ticks, stale_commands

    @property
    def crash_log(self) -> Path:
        return self.run_dir / "crash_log.csv"

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / checkpoint_name(self.spec)

    @property
    def speedup(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.nan


def run_summary(crash_log: Path, t_end: float) -> Summary:
    """Table 1's metrics over the episodes that ended by `t_end` (simulated s).

    A ROS run is stopped a few ticks after its clock reaches t_end; the rows
    written after that are left out, so both paths count the same window.
    """
    rows = [row for row in read_crash_log(crash_log) if row.end_time <= t_end] if crash_log.exists() else []
    # The sim clock starts at 0 and ran to t_end: the driving after the last crash is training time too
    # (the figures' windows and the uncounted time below need it).
    return summarize(session_from_crash_rows(crash_log.name, rows, start_time=0.0, end_time=t_end))


class ProgressBar:
    """One status line per run: simulated time, episodes, crashes, mean crash-free duration, speed."""

    def __init__(self, label: str, total_s: float, stream=None, every_s: float = 10.0):
        self.label, self.total_s, self.stream = label, total_s, stream or sys.stderr
        self.tty = self.stream.isatty()
        self.every_s = 0.2 if self.tty else every_s
        self.started = time.monotonic()
        self._last = -math.inf

    def update(self, sim_time: float, crashes: int, mean_duration: float, final: bool = False) -> None:
        now = time.monotonic()
        if not final and now - self._last < self.every_s:
            return
        self._last = now
        frac = min(1.0, sim_time / self.total_s) if self.total_s > 0 else 1.0
        bar = "#" * int(frac * 20) + "-" * (20 - int(frac * 20))
        wall = now - self.started
        speed = sim_time / wall if wall > 0 else 0.0
        mean = "  -  " if math.isnan(mean_duration) else f"{mean_duration:5.2f}"
        line = (f"[{self.label:>17}] |{bar}| {sim_time / 60:6.2f}/{self.total_s / 60:.1f} sim min  "
                f"episodes {crashes + 1:4d}  crashes {crashes:4d}  mean crash-free {mean} s  x{speed:5.1f}")
        if self.tty:
            self.stream.write("\r" + line + ("\n" if final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()


def train(spec: RunSpec, run_dir: Path, path: str = "ros", progress: bool = True, stream=None,
          extra_overrides: dict[str, dict] | None = None) -> RunOutcome:
    """Run one row to `spec.minutes` simulated minutes through the ROS graph or headless
    (`extra_overrides`: node parameters beyond the row's, see node_overrides)."""
    if path not in PATHS:
        raise ValueError(f"path must be one of {PATHS}, got {path!r}")
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    overrides = node_overrides(spec, run_dir, extra_overrides)
    bar = ProgressBar(spec.label if spec.learn else f"eval {spec.name}", spec.minutes * 60.0, stream) \
        if progress else None
    lockstep = {}
    if path == "headless":
        sim_time, wall_time, peaks_kb = _train_headless(spec, overrides, bar)
    else:
        sim_time, wall_time, peaks_kb, lockstep = _train_ros(spec, overrides, bar, single=path == "ros-single")
    summary = run_summary(run_dir / "crash_log.csv", spec.minutes * 60.0)
    if bar is not None:
        bar.update(sim_time, summary.crashes, summary.mean_duration, final=True)
    return RunOutcome(spec, path, run_dir, sim_time, wall_time, max(peaks_kb.values()) / 1024.0,
                      sum(peaks_kb.values()) / 1024.0, summary, lockstep)


def _train_headless(spec: RunSpec, overrides: dict, bar: ProgressBar | None):
    from qpicar_ros.headless import HeadlessRun

    run = HeadlessRun(overrides)
    started = time.monotonic()

    def report(sim_time, crashes, mean_duration):
        if bar is not None:
            bar.update(sim_time, crashes, mean_duration)

    run.run_until(spec.minutes * 60.0, report)
    run.close()
    wall = time.monotonic() - started
    return run.sim_time, wall, {"self": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}


# Nodes start in a few s (the agent imports torch); a loaded machine may take much longer.
GRAPH_START_TIMEOUT = 90.0  # wall s for the nodes to come up, and at most without a /clock advance


def _train_ros(spec: RunSpec, overrides: dict, bar: ProgressBar | None, single: bool = False):
    """The sim graph in a domain of its own, watched by a RunMonitorNode: as processes (qpicar_ros.launcher)
    or, `single`, as nodes in the monitor's executor.

    The sim starts last, once the other nodes listen, so its first tick finds them: a tick that the
    lockstep timeout advances while a command is still on its way would start a second command chain.
    """
    from qpicar_ros import graphs
    from qpicar_ros.launcher import launch_graph

    env, context, executor, monitor = _private_domain()
    if single:
        def launch_graph(specs, node_overrides, env, output):  # noqa: F811 - same call, nodes in this process
            return _InProcessGraph(specs, node_overrides, executor, context)

    t_end = spec.minutes * 60.0
    nodes = graphs.graph("sim")
    sim_nodes = tuple(n for n in nodes if n.name == "sim")
    others = tuple(n for n in nodes if n.name != "sim")
    started = time.monotonic()
    graph_log = open(Path(overrides["recovery"]["crash_log"]).parent / "graph.log", "a")  # every node's output
    parts = [launch_graph(others, {k: v for k, v in overrides.items() if k != "sim"}, env=env, output=graph_log)]
    peaks_kb: dict[int, int] = {}  # pid -> VmHWM
    try:
        _spin_until(executor, parts, lambda: monitor.listeners_ready(len(others)), "the nodes to come up")
        parts.append(launch_graph(sim_nodes, {"sim": overrides["sim"]}, env=env, output=graph_log))
        last_advance, last_time, last_peak = time.monotonic(), -1.0, 0.0
        while monitor.sim_time < t_end:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if monitor.sim_time > last_time:
                last_advance, last_time = now, monitor.sim_time
            _check_alive(parts, monitor.sim_time, graph_log.name)
            if now - last_advance > GRAPH_START_TIMEOUT:
                raise RuntimeError(f"{spec.name}: the sim clock has not advanced for {GRAPH_START_TIMEOUT:.0f} s")
            if now - last_peak > 1.0:
                _sample_peaks(parts, peaks_kb)
                last_peak = now
            if bar is not None:
                bar.update(monitor.sim_time, len(monitor.crashes), monitor.mean_duration)
        intruders = sorted(set(monitor.foreign_nodes()) - {f"/{n.name}" for n in nodes})
        if intruders:
            raise RuntimeError(f"{spec.name}: foreign nodes joined ROS domain {env['ROS_DOMAIN_ID']} during the "
                               f"run ({', '.join(intruders)}): its numbers are not trustworthy")
    finally:
        _sample_peaks(parts, peaks_kb)
        for g in reversed(parts):  # the sim first: nothing drives while the others save
            g.stop()
        graph_log.close()
        wall = time.monotonic() - started
        executor.remove_node(monitor)
        monitor.destroy_node()
        executor.shutdown()
        context.try_shutdown()
    if single or not peaks_kb:  # one process, or no /proc: what getrusage knows (the largest process so far)
        usage = resource.RUSAGE_SELF if single else resource.RUSAGE_CHILDREN
        peaks_kb = {"self": resource.getrusage(usage).ru_maxrss}
    return monitor.sim_time, wall, peaks_kb, monitor.lockstep


class _InProcessGraph:
    """Nodes of a graph built in this process on `executor` (the launcher's handle, for one process)."""

    def __init__(self, specs, node_overrides: dict, executor, context):
        import rclpy.logging
        from rclpy.parameter import Parameter

        from qpicar_ros import graphs

        self.processes = []  # no child processes: memory is this process's
        self.executor = executor
        self.nodes = []
        for spec in specs:
            params = graphs.node_parameters(spec, node_overrides.get(spec.name))
            overrides = [Parameter(k, value=list(v) if isinstance(v, tuple) else v) for k, v in params.items()]
            # The processes path writes node output to graph.log; here it would flood the progress lines.
            rclpy.logging.set_logger_level(spec.name, rclpy.logging.LoggingSeverity.WARN)
            node = _node_class(spec.executable)(context=context, parameter_overrides=overrides)
            executor.add_node(node)
            self.nodes.append(node)

    def alive(self) -> bool:
        return True

    def stop(self, timeout: float = 10.0) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()  # the agent saves its checkpoint here, as on Ctrl-C
        self.nodes = []


def _node_class(executable: str):
    """The node class behind a console script (`module:main` -> the module's one Node subclass)."""
    import importlib
    from importlib import metadata

    from rclpy.node import Node

    (entry,) = [ep for ep in metadata.entry_points(group="console_scripts", name=executable)
                if ep.value.startswith(("qpicar_ros.", "sim_bridge."))]
    module = importlib.import_module(entry.value.partition(":")[0])
    (cls,) = [c for c in vars(module).values()
              if isinstance(c, type) and issubclass(c, Node) and c is not Node and c.__module__ == module.__name__]
    return cls


# Discovery on localhost takes well under this; a domain with any node in it after it is someone else's.
DOMAIN_CHECK_S = 1.0
DOMAIN_TRIES = 10


def _private_domain():
    """(env, context, executor, monitor) on a claimed ROS domain that no node uses.

    ros_env.claim_domain_id only knows the domains other claimers hold; a manual run with
    ROS_DOMAIN_ID=N does not take the lock, and its nodes would talk to ours (foreign
    cmd_vel, sonars, clocks), so a domain with any node already in it is skipped.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from qpicar_ros.ros_env import isolated_env
    from qpicar_ros.run_monitor import RunMonitorNode

    busy = []
    for _ in range(DOMAIN_TRIES):
        env = isolated_env()
        context = Context()
        rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
        executor = SingleThreadedExecutor(context=context)
        monitor = RunMonitorNode(context=context)
        executor.add_node(monitor)
        deadline = time.monotonic() + DOMAIN_CHECK_S
        while time.monotonic() < deadline and not monitor.foreign_nodes():
            executor.spin_once(timeout_sec=0.05)
        foreign = monitor.foreign_nodes()
        if not foreign:
            return env, context, executor, monitor
        busy.append(f"{env['ROS_DOMAIN_ID']} ({', '.join(foreign[:3])})")
        executor.remove_node(monitor)
        monitor.destroy_node()
        executor.shutdown()
        context.try_shutdown()
    raise RuntimeError(f"no free ROS domain: in use by unlocked runs: {'; '.join(busy)}")


def _spin_until(executor, parts, predicate, what: str) -> None:
    deadline = time.monotonic() + GRAPH_START_TIMEOUT
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {GRAPH_START_TIMEOUT:.0f} s waiting for {what}")
        _check_alive(parts, 0.0, "graph.log")
        executor.spin_once(timeout_sec=0.05)


def _check_alive(parts, sim_time: float, log_name: str) -> None:
    for g in parts:
        if not g.alive():
            dead = [p.name for p in g.processes if p.returncode is not None]
            raise RuntimeError(f"node {', '.join(dead)} exited at sim time {sim_time:.1f} s (see {log_name})")


def _sample_peaks(parts, peaks_kb: dict) -> None:
    """Record the peak resident set (VmHWM, kB) of every live process of the graph (nothing without /proc)."""
    for pid in (p.pid for g in parts for p in g.processes if p.returncode is None):
        try:
            for line in Path(f"/proc/{pid}/status").read_text().splitlines():
                if line.startswith("VmHWM:"):
                    peaks_kb[pid] = max(peaks_kb.get(pid, 0), int(line.split()[1]))
        except (OSError, ValueError):
            continue


# --------------------------------------------------------------------------- greedy evaluation


@dataclass
class EvalOutcome:
    name: str
    label: str
    runs: int
    minutes: float
    crashes: list[int]  # per run
    first_crash: list[float]  # per run: simulated s to the first crash, or the run length if none
    wall_time: float

    @property
    def clean_runs(self) -> int:
        return sum(1 for c in self.crashes if c == 0)


def evaluate(trained: RunOutcome, runs: int, minutes: float, seed: int, path: str = "headless",
             progress: bool = True, stream=None) -> EvalOutcome:
    """Greedy runs (learn=false) of a trained policy from fixed seeds: crashes and crash-free time per run."""
    t_end = minutes * 60.0
    crashes, first_crash = [], []
    started = time.monotonic()
    for i in range(runs):
        spec = replace(trained.spec, name=f"{trained.spec.name}_eval{i}", minutes=minutes, seed=seed + 10 * i,
                       learn=False, checkpoint_in=str(trained.checkpoint))
        outcome = train(spec, trained.run_dir / "eval" / f"run{i:02d}", path, progress=False)
        crashes.append(outcome.summary.crashes)
        first_crash.append(outcome.summary.crash_times[0] if outcome.summary.crashes else t_end)
    result = EvalOutcome(trained.spec.name, trained.spec.label, runs, minutes, crashes, first_crash,
                         time.monotonic() - started)
    if progress:
        stream = stream or sys.stderr
        stream.write(f"[{'greedy ' + trained.spec.name:>17}] {runs} runs x {minutes:g} sim min: "
                     f"{result.clean_runs} without a crash, crashes per run {crashes}, "
                     f"{result.wall_time:.1f} s wall\n")
        stream.flush()
    return result


# --------------------------------------------------------------------------- results


def _fmt(value, digits=2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def table1_markdown(outcomes: list[RunOutcome]) -> str:
    """Table 1 of the report, our simulated rows beside its real-car numbers."""
    head = ["metric"]
    for o in outcomes:
        if o.spec.name in REPORT_TABLE1:
            head.append(f"{o.spec.label}: report")
        head.append(f"{o.spec.label}: ours")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def row(title, ours, theirs):
        cells = [title]
        for o in outcomes:
            if o.spec.name in REPORT_TABLE1:
                cells.append(theirs(REPORT_TABLE1[o.spec.name]))
            cells.append(ours(o))
        lines.append("| " + " | ".join(cells) + " |")

    row("average duration of driving without a crash (s)",
        lambda o: _fmt(o.summary.mean_duration), lambda r: _fmt(r.mean_duration))
    row("total number of crashes", lambda o: str(o.summary.crashes), lambda r: str(r.crashes))
    row("training time (min)", lambda o: _fmt(o.spec.minutes, 1), lambda r: _fmt(float(r.minutes), 0))
    row("beats the report's average duration", lambda o: _beats(o), lambda r: "")
    # Not in the report. Its average leaves out the driving after the last crash (no episode ends there), so a
    # learner that stops crashing early scores low; these two rows show that stretch and time per crash.
    row("crash-free driving after the last crash (s; not in the average)",
        lambda o: _fmt(o.summary.uncounted_time, 0), lambda r: "")
    row("training time per crash (s)", lambda o: _fmt(o.summary.training_time / o.summary.crashes
                                                       if o.summary.crashes else math.nan, 1),
        lambda r: _fmt(r.minutes * 60.0 / r.crashes, 1))
    return "\n".join(lines) + "\n"


def _beats(o: RunOutcome) -> str:
    target = REPORT_TABLE1.get(o.spec.name) or REPORT_TABLE1["dqn_softplus"]  # modern: the report's best DQN
    if math.isnan(o.summary.mean_duration):
        return "-"
    mean = o.summary.mean_duration
    if o.spec.minutes < target.minutes:
        return f"n/a: {o.spec.minutes:g} of its {target.minutes:g} min"
    return f"yes: {mean:.2f} > {target.mean_duration}" if mean > target.mean_duration \
        else f"no: {mean:.2f} <= {target.mean_duration}"


def eval_markdown(evals: list[EvalOutcome]) -> str:
    lines = ["| policy (greedy) | runs x sim min | runs without a crash | crashes (total) | "
             "mean crash-free time to the first crash (s) |",
             "|---|---|---|---|---|"]
    for e in evals:
        lines.append(f"| {e.label} | {e.runs} x {_fmt(e.minutes, 1)} | {e.clean_runs}/{e.runs} | {sum(e.crashes)} | "
                     f"{_fmt(sum(e.first_crash) / len(e.first_crash) if e.first_crash else math.nan, 1)} |")
    return "\n".join(lines) + "\n"


def runs_markdown(outcomes: list[RunOutcome]) -> str:
    lines = ["| row | path | seeds (sim, recovery, agent) | simulated (min) | wall (s) | simulated / wall | "
             "peak memory (MB): largest process / all | "
             "lockstep (the sim's last 1 Hz diagnostics): ticks / timeout ticks / late commands |",
             "|---|---|---|---|---|---|---|---|"]
    for o in outcomes:
        seeds = ", ".join(str(v) for v in o.spec.seeds.values())
        health = " / ".join(str(o.lockstep.get(k, "?")) for k in ("ticks", "timeout_ticks", "stale_commands")) \
            if o.lockstep else "-"
        lines.append(f"| {o.spec.label} | {o.path} | {seeds} | {_fmt(o.sim_time / 60.0)} | {_fmt(o.wall_time, 1)} | "
                     f"{_fmt(o.speedup, 1)}x | {_fmt(o.peak_rss_mb, 0)} / {_fmt(o.graph_rss_mb, 0)} | {health} |")
    return "\n".join(lines) + "\n"


def write_results(out_dir: Path, command: str, outcomes: list[RunOutcome], evals: list[EvalOutcome],
                  figures: list[Path], total_wall: float, eval_path: str) -> Path:
    """table.md (what the command prints) and results.json (every number, for scripts)."""
    out_dir = Path(out_dir)
    text = [f"# qpicar_ros experiment, {time.strftime('%Y-%m-%d %H:%M:%S %Z')}", "",
            f"Command: `{command}`", "",
            f"Machine: {platform.node()}, {platform.processor() or platform.machine()}, Python "
            f"{platform.python_version()}; total wall time {total_wall:.1f} s.", "",
            "## Training (Table 1 of the report: the real car, wall-clock s; ours: simulated s)", "",
            table1_markdown(outcomes), "", "## Runs", "", runs_markdown(outcomes)]
    if evals:
        text += ["", f"## Greedy evaluation (learn=false, fixed seeds, {eval_path} path)", "", eval_markdown(evals)]
    if figures:
        text += ["", "## Figures", ""] + [f"![{p.stem}]({p.relative_to(out_dir)})" for p in figures]
    table = "\n".join(text) + "\n"
    atomic_write_bytes(out_dir / "table.md", table.encode())
    record = {
        "command": command,
        "total_wall_s": total_wall,
        "runs": [{"name": o.spec.name, "label": o.spec.label, "path": o.path, "seeds": o.spec.seeds,
                  "agent": o.spec.agent, "minutes": o.spec.minutes, "sim_time_s": o.sim_time,
                  "wall_time_s": o.wall_time, "speedup": o.speedup, "peak_rss_mb": o.peak_rss_mb,
                  "graph_rss_mb": o.graph_rss_mb, "lockstep": o.lockstep,
                  "mean_duration_s": o.summary.mean_duration, "crashes": o.summary.crashes,
                  "report": asdict(REPORT_TABLE1[o.spec.name]) if o.spec.name in REPORT_TABLE1 else None,
                  "crash_log": str(o.crash_log.relative_to(out_dir)),
                  "checkpoint": str(o.checkpoint.relative_to(out_dir))} for o in outcomes],
        "evaluation": [{**asdict(e), "clean_runs": e.clean_runs, "path": eval_path} for e in evals],
    }
    atomic_write_bytes(out_dir / "results.json", json.dumps(record, indent=2, default=_json_default).encode())
    return out_dir / "table.md"


def _json_default(value):
    if isinstance(value, float) and math.isnan(value):
        return None
    return str(value)


def write_figures(out_dir: Path, outcomes: list[RunOutcome]) -> list[Path]:
    """Figures 10 and 11 of the report (crashes per 10- and 5-minute window) and crash-free durations."""
    from qpicar_ros import plots

    fig_dir = Path(out_dir) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    labelled = {o.spec.label: o.summary for o in outcomes}
    return plots.write_report_figures(labelled, fig_dir)


@dataclass
class ExperimentResult:
    out_dir: Path
    table: str
    outcomes: list[RunOutcome]
    evals: list[EvalOutcome]


def run_experiment(specs: list[RunSpec], out_dir: Path, command: str, path: str = "ros",
                   eval_runs: int = 10, eval_minutes: float = 10.0, eval_seed: int = 1000,
                   eval_path: str = "headless", figures: bool = True, progress: bool = True,
                   stream=None, on_row: Callable[[RunOutcome], None] | None = None) -> ExperimentResult:
    """Train every row, evaluate every trained policy, write the results folder."""
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir} exists and is not empty: results are never overwritten")
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    atomic_write_bytes(out_dir / "command.txt", (command + "\n").encode())
    outcomes = []
    for spec in specs:
        outcome = train(spec, out_dir / spec.name, path, progress, stream)
        outcomes.append(outcome)
        if on_row is not None:
            on_row(outcome)
    evals = [evaluate(o, eval_runs, eval_minutes, eval_seed, eval_path, progress, stream)
             for o in outcomes] if eval_runs > 0 else []
    figure_paths = write_figures(out_dir, outcomes) if figures else []
    table_path = write_results(out_dir, command, outcomes, evals, figure_paths, time.monotonic() - started,
                               eval_path)
    return ExperimentResult(out_dir, table_path.read_text(), outcomes, evals)
