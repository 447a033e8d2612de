"""The experiment's results folder from its records: table.md, results.json and the figures.

ROS-free and simulator-free: the runs and evaluations come in as the plain dicts results.json holds
(sim_bridge/experiment/outcome.py writes them), so every table here can be rendered again from a
results.json alone (sim_bridge/reports/readme_results.py does, for the README).
"""
import json
import math
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from qpicar_ros.core.crash_stats import Summary


@dataclass(frozen=True)
class ReportColumn:
    """One column of Table 1 of the report (msg_notes/facts.md): the real car, wall-clock seconds."""

    mean_duration: float  # s
    crashes: int
    minutes: float


REPORT_TABLE1 = {
    "qtable": ReportColumn(9.95, 466, 120),
    "dqn_relu": ReportColumn(24.22, 158, 75),
    "dqn_softplus": ReportColumn(26.81, 146, 75),
}
BEST_DQN = "dqn_softplus"  # what a row the report does not have (DQN modern) is measured against


def report_target(name: str) -> ReportColumn:
    """The report's column a row is measured against: its own, else the report's best DQN."""
    return REPORT_TABLE1.get(name) or REPORT_TABLE1[BEST_DQN]


def fmt(value, digits=2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and math.isnan(value))


def table1_markdown(runs: list[dict], evals: list[dict] | None = None) -> str:
    """Table 1 of the report, our simulated rows beside its real-car numbers; with `evals`, a greedy row."""
    head = ["metric"]
    for r in runs:
        if r["name"] in REPORT_TABLE1:
            head.append(f"{r['label']}: report")
        head.append(f"{r['label']}: ours")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def row(title, ours, theirs):
        cells = [title]
        for r in runs:
            if r["name"] in REPORT_TABLE1:
                cells.append(theirs(REPORT_TABLE1[r["name"]]))
            cells.append(ours(r))
        lines.append("| " + " | ".join(cells) + " |")

    row("average duration of driving without a crash (s)",
        lambda r: fmt(r["mean_duration_s"]), lambda c: fmt(c.mean_duration))
    row("total number of crashes", lambda r: str(r["crashes"]), lambda c: str(c.crashes))
    row("training time (min)", lambda r: fmt(r["minutes"], 1), lambda c: fmt(float(c.minutes), 0))
    row("beats the report's average duration", beats, lambda c: "")
    # Not in the report. Its average leaves out the driving after the last crash (no episode ends there), so a
    # learner that stops crashing early scores low; these two rows show that stretch and time per crash.
    row("crash-free driving after the last crash (s; not in the average)",
        lambda r: fmt(r["uncounted_time_s"], 0), lambda c: "")
    row("training time per crash (s)", lambda r: fmt(r["training_time_s"] / r["crashes"]
                                                     if r["crashes"] else math.nan, 1),
        lambda c: fmt(c.minutes * 60.0 / c.crashes, 1))
    if evals:
        clean = {(e["name"], e.get("profile")): str(e["clean_runs"]) for e in evals}
        row(f"greedy evaluation: {evals[0]['minutes']:g}-minute runs without a crash (of {evals[0]['runs']})",
            lambda r: clean.get((r["name"], r.get("profile")), "-"), lambda c: "")
    return "\n".join(lines) + "\n"


def by_profile(items: list[dict]) -> dict:
    """{profile: its items} in first-seen order (profile None: the sim's default, a run without --profiles)."""
    groups: dict = {}
    for item in items:
        groups.setdefault(item.get("profile"), []).append(item)
    return groups


def profile_title(profile) -> str:
    return f", `{profile}` profile" if profile else ""


def beats(run: dict) -> str:
    """Whether a row's average crash-free duration beats the report's (its own row, else the best DQN)."""
    target = report_target(run["name"])
    mean = run["mean_duration_s"]
    if _missing(mean):
        return "-"
    if run["minutes"] < target.minutes:
        return f"n/a: {run['minutes']:g} of its {target.minutes:g} min"
    return f"yes: {mean:.2f} > {target.mean_duration}" if mean > target.mean_duration \
        else f"no: {mean:.2f} <= {target.mean_duration}"


DRIVING_COLUMNS = (("forward_share", "forward share", 2), ("laps", "laps", 1), ("coverage", "coverage", 2),
                   ("mean_wall_distance", "wall distance (m)", 3),
                   ("reward_report_text", "reward/step report_text", 1),
                   ("reward_original", "reward/step original", 1))  # driving_metrics.DrivingLog.record


def driving_cells(driving: dict | None) -> list[str]:
    return [fmt((driving or {}).get(key, math.nan), digits) for key, _, digits in DRIVING_COLUMNS]


def eval_markdown(evals: list[dict], link_prefix: str = "") -> str:
    """The greedy-evaluation table; picture links are relative to the results folder, prefixed by `link_prefix`."""
    head = ["policy (greedy)", "profile", "runs x sim min", "runs without a crash", "crashes (total)",
            "mean crash-free time to the first crash (s)", "simulated s per crash",
            *(title for _, title, _ in DRIVING_COLUMNS), "pictures"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in evals:
        first = e["first_crash"]
        pictures = ", ".join(f"[{kind}]({link_prefix}{p})" for kind, p in e.get("pictures", {}).items()) or "-"
        cells = [e["label"], e.get("profile") or "default", f"{e['runs']} x {fmt(e['minutes'], 1)}",
                 f"{e['clean_runs']}/{e['runs']}", str(sum(e["crashes"])),
                 fmt(sum(first) / len(first) if first else math.nan, 1), per_crash(e),
                 *driving_cells(e.get("driving_mean")),
                 pictures]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def per_crash(e: dict) -> str:
    """Simulated time of all of a policy's greedy runs over their crashes: its crash-free time, every run counted."""
    crashes = sum(e["crashes"])
    total_s = e["runs"] * e["minutes"] * 60.0
    return fmt(total_s / crashes, 1) if crashes else f"> {total_s:.0f} (no crash)"


def training_driving_markdown(runs: list[dict]) -> str:
    """The driving metrics of each training run (epsilon-greedy, recovery included in the poses)."""
    head = ["row", "profile", *(title for _, title, _ in DRIVING_COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in runs:
        lines.append("| " + " | ".join([r["label"], r.get("profile") or "default",
                                        *driving_cells(r.get("driving"))]) + " |")
    return "\n".join(lines) + "\n"


def runs_markdown(runs: list[dict]) -> str:
    lines = ["| row | path | seeds (sim, recovery, agent) | simulated (min) | wall (s) | simulated / wall | "
             "peak memory (MB): largest process / all | "
             "lockstep (the sim's last 1 Hz diagnostics): ticks / timeout ticks / late commands |",
             "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        seeds = ", ".join(str(v) for v in r["seeds"].values())
        lockstep = r["lockstep"]
        health = " / ".join(str(lockstep.get(k, "?")) for k in ("ticks", "timeout_ticks", "stale_commands")) \
            if lockstep else "-"
        label = r["label"] + (f" [{r['profile']}]" if r.get("profile") else "")
        lines.append(f"| {label} | {r['path']} | {seeds} | {fmt(r['sim_time_s'] / 60.0)} | "
                     f"{fmt(r['wall_time_s'], 1)} | {fmt(r['speedup'], 1)}x | {fmt(r['peak_rss_mb'], 0)} / "
                     f"{fmt(r['graph_rss_mb'], 0)} | {health} |")
    return "\n".join(lines) + "\n"


def results_markdown(record: dict) -> str:
    """table.md: what `qpicar experiment` prints, from a results.json record."""
    runs, evals = record["runs"], record["evaluation"]
    text = [f"# qpicar_ros experiment, {record['date']}", "",
            f"Command: `{record['command']}`", "",
            f"Machine: {record['machine']}; total wall time {record['total_wall_s']:.1f} s.", "",
            ]
    for profile, group in by_profile(runs).items():
        text += [f"## Training{profile_title(profile)} (Table 1 of the report: the real car, wall-clock s; ours: "
                 "simulated s)", "", table1_markdown(group), ""]
    text += ["## Driving during training (sim_bridge/reports/driving_metrics.py)", "",
             training_driving_markdown(runs), "",
             "## Runs", "", runs_markdown(runs)]
    if evals:
        text += ["", f"## Greedy evaluation (learn=false, fixed seeds, {evals[0]['path']} path; learners and "
                 "baselines alike)", "", eval_markdown(evals),
                 "Driving metrics (sim_bridge/reports/driving_metrics.py), means over the runs: share of forward "
                 "actions "
                 "among the driving ticks, net laps around the arena centre, share of the arena's 5 cm cells "
                 "visited, mean distance of the car's centre from the wall; the mean reward per agent step under "
                 "each reward of qpicar_ros/learning/reward.py (headless path only: '-' through ROS). Pictures: "
                 "run 0's path (crashes marked) and its animation."]
    text += [f"\n{note}" for note in record.get("notes", [])]
    if record["figures"]:
        text += ["", "## Figures", ""] + [f"![{Path(p).stem}]({p})" for p in record["figures"]]
    return "\n".join(text) + "\n"


def write_results(out_dir: Path, command: str, runs: list[dict], evals: list[dict], figures: list[Path],
                  total_wall: float, notes: tuple[str, ...] = ()) -> Path:
    """results.json (every number, for scripts) and table.md (rendered from it) in `out_dir`."""
    out_dir = Path(out_dir)
    for r in runs:
        r["report"] = asdict(REPORT_TABLE1[r["name"]]) if r["name"] in REPORT_TABLE1 else None
    record = {
        "command": command,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "machine": f"{platform.node()}, {platform.processor() or platform.machine()}, "
                   f"Python {platform.python_version()}",
        "total_wall_s": total_wall,
        "runs": runs,
        "evaluation": evals,
        "figures": [str(Path(p).relative_to(out_dir)) for p in figures],
        "notes": list(notes),  # what the experiment left out and why (e.g. the SB3 peer row)
    }
    atomic_write_bytes(out_dir / "results.json", json.dumps(record, indent=2, default=str).encode())
    atomic_write_bytes(out_dir / "table.md", results_markdown(record).encode())
    return out_dir / "table.md"


def write_figures(out_dir: Path, summaries: dict[str, Summary]) -> list[Path]:
    """Figures 10 and 11 of the report (crashes per 10- and 5-minute window) and crash-free durations,
    one line per label."""
    from sim_bridge.reports import plots

    fig_dir = Path(out_dir) / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    return plots.write_report_figures(summaries, fig_dir)
