"""A sweep's records -> results.json (statistics over seeds) -> table.md and figures.

`results(...)` computes; `markdown(results)` and `figures(results, dir)` only read what it computed, so
the README's results section can be rendered from a committed results.json alone:

    python -m sim_bridge.sweep.summary docs/results/sweep/results.json             # prints the markdown tables
    python -m sim_bridge.sweep.summary docs/results/sweep/results.json README.md   # rewrites the README's section
"""
import json
import math
import platform
import sys
import time
from pathlib import Path

from qpicar_ros.core.atomic_io import atomic_write_bytes
from sim_bridge.reports import stats
from sim_bridge.reports.readme_results import with_results
from sim_bridge.reports.results_report import REPORT_TABLE1
from sim_bridge.sweep.grid import SweepSpec

# Per-run metrics summarised over seeds (record["result"] keys), with their table titles.
METRICS = {
    "mean_duration_s": "average duration of driving without a crash (s)",
    "crashes": "total number of crashes",
    "training_time_per_crash_s": "training time per crash (s)",
    "uncounted_time_s": "crash-free driving after the last crash (s; not in the average)",
    "final_greedy_crash_free_s": "greedy policy after training: crash-free drive (s, at most the drive's length)",
}


def report_target(row: str) -> tuple[str, object]:
    """The report's column a row is compared with: its own, or (DQN modern) the report's best DQN."""
    name = row if row in REPORT_TABLE1 else "dqn_softplus"
    return name, REPORT_TABLE1[name]


def beats(estimate: stats.Estimate, minutes: float, row: str) -> dict:
    """"yes" only when the whole 95 % interval of the mean crash-free duration is above the report's."""
    name, target = report_target(row)
    out = {"against": name, "report": target.mean_duration}
    if minutes < target.minutes:
        return {**out, "verdict": "n/a", "text": f"n/a: {minutes:g} of its {target.minutes:g} min"}
    if estimate.n < 2 or math.isnan(estimate.low):
        return {**out, "verdict": "n/a", "text": "n/a: fewer than two seeds"}
    if estimate.above(target.mean_duration):
        return {**out, "verdict": "yes", "text": f"yes: {estimate.low:.2f} > {target.mean_duration}"}
    where = "interval contains it" if estimate.high >= target.mean_duration else "interval below it"
    return {**out, "verdict": "no", "text": f"no: {where}"}


def _configuration_summary(config, records: list[dict]) -> dict:
    by_seed = sorted(records, key=lambda r: r["seed"])
    metrics = {}
    for key in METRICS:
        values = [r["result"][key] for r in by_seed]
        # A run without a crash has no mean duration and no time per crash: left out, and counted.
        kept = [v for v in values if v is not None]
        metrics[key] = {**stats.estimate(kept).as_dict(), "missing": len(values) - len(kept)}
    mean_duration = _as_estimate(metrics["mean_duration_s"])
    competence = stats.competence([r["result"]["competence_min"] for r in by_seed], [config.minutes] * len(by_seed))
    curve = []
    if by_seed:
        for i, point in enumerate(by_seed[0]["result"]["curve"]):
            per_seed = [sum(r["result"]["curve"][i]["crash_free_s"]) / len(r["result"]["curve"][i]["crash_free_s"])
                        / 60.0 for r in by_seed]
            curve.append({"minute": point["minute"], "crash_free_min": stats.estimate(per_seed).as_dict()})
    row = config.spec(0)
    return {
        "name": config.name, "row": config.row, "label": row.label, "minutes": config.minutes,
        "overrides": config.overrides, "agent": row.agent, "seeds": [r["seed"] for r in by_seed],
        "report": {"row": report_target(config.row)[0], **vars(report_target(config.row)[1])},
        "metrics": metrics,
        "beats_report": beats(mean_duration, config.minutes, config.row),
        "competence": competence.as_dict(),
        "curve": curve,
        "runs": [{"seed": r["seed"], "seeds": r["seeds"], "timing": r["timing"],
                  **{k: r["result"][k] for k in (*METRICS, "competence_min")}} for r in by_seed],
    }


def results(spec: SweepSpec, records: list[dict], command: str, backend: str, workers: int, wall_s: float) -> dict:
    by_config = {c.name: [] for c in spec.configurations}
    for r in records:
        by_config[r["configuration"]].append(r)
    return {
        "command": command,
        "created": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "machine": f"{platform.node()}, {platform.machine()}, Python {platform.python_version()}",
        "backend": backend, "workers": workers, "wall_s": wall_s,
        "statistics": {"confidence": stats.CONFIDENCE, "method": f"{stats.METHOD} bootstrap (scipy.stats.bootstrap)",
                       "resamples": stats.RESAMPLES, "seed": stats.BOOTSTRAP_SEED,
                       "iqm": "scipy.stats.trim_mean(x, 0.25)"},
        "sweep": spec.as_dict(),
        "configurations": [_configuration_summary(c, by_config[c.name]) for c in spec.configurations],
    }


def _as_estimate(d: dict) -> stats.Estimate:
    """An Estimate back from results.json (null for NaN)."""
    return stats.Estimate(**{k: _nan(v) for k, v in d.items() if k != "missing"})


def _estimate(d: dict | None, digits: int = 2) -> str:
    return "-" if d is None else stats.format_estimate(_as_estimate(d), digits)


def _iqm(d: dict, digits: int = 2) -> str:
    if not d["n"]:
        return "-"
    if d["iqm_low"] is None:
        return f"{d['iqm']:.{digits}f}"
    return f"{d['iqm']:.{digits}f} [{d['iqm_low']:.{digits}f}, {d['iqm_high']:.{digits}f}]"


def _competence(c: dict) -> str:
    if c["estimate"] is None:
        return f"not reached (0/{c['n']} seeds)"
    text = _estimate(c["estimate"], 1)
    return f">= {text} ({c['reached']}/{c['n']} seeds reached it)" if c["lower_bound"] else text


def _nan(value):
    return math.nan if value is None else value


def markdown(res: dict) -> str:
    """Table 1 of the report beside ours (mean ± 95 % CI over seeds), the learning table, per-seed runs."""
    sweep = res["sweep"]
    configs = res["configurations"]
    ci = (f"mean ± half-width [{res['statistics']['confidence']:.0%} {res['statistics']['method']}, "
          f"{res['statistics']['resamples']} resamples] over seeds; IQM: interquartile mean")
    lines = [f"Seeds per configuration: {len(sweep['seeds'])} ({sweep['path']} path). {ci}. The report's numbers are "
             "the real car's single runs (wall-clock s); ours are simulated s. A row beats the report only when the "
             "whole interval of its mean is above the report's value.", "",
             "| configuration | training (min) | report: average crash-free (s) | ours: average crash-free (s) | "
             "IQM | beats the report | report: crashes | ours: crashes | training time per crash (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for c in configs:
        m, rep = c["metrics"], c["report"]
        own = c["row"] == rep["row"]
        rep_dur = f"{rep['mean_duration']}" if own else f"({rep['mean_duration']}, {rep['row']})"
        lines.append(f"| {c['label']} | {c['minutes']:g} | {rep_dur} | {_estimate(m['mean_duration_s'])} | "
                     f"{_iqm(m['mean_duration_s'])} | {c['beats_report']['text']} | {rep['crashes'] if own else '-'} | "
                     f"{_estimate(m['crashes'], 1)} | {_estimate(m['training_time_per_crash_s'], 1)} |")
    when = (f"every {sweep['curve_every_min']:g} training min" if sweep["path"] == "headless" and
            sweep["curve_every_min"] > 0 else "after training only")
    lines += ["", f"Greedy evaluation (learn=false, {sweep['eval_runs']} drive(s) of {sweep['eval_minutes']:g} "
              f"simulated min on seeds from {sweep['eval_seed']}, {when}; not training time). "
              "Time to competence: training minutes until the greedy policy first drives "
              f"{sweep['eval_minutes']:g} min without a crash (seeds that never did count with their whole "
              "training: a lower bound).", "",
              "| configuration | time to competence (min) | greedy after training: crash-free (s) | "
              "crash-free driving after the last crash (s) |", "|---|---|---|---|"]
    for c in configs:
        m = c["metrics"]
        lines.append(f"| {c['label']} | {_competence(c['competence'])} | {_estimate(m['final_greedy_crash_free_s'], 1)}"
                     f" | {_estimate(m['uncounted_time_s'], 0)} |")
    return "\n".join(lines) + "\n"


def runs_markdown(res: dict) -> str:
    lines = ["| configuration | seed | seeds (sim, recovery, agent) | average crash-free (s) | crashes | "
             "competence (min) | wall (s): training / greedy curve | simulated / wall |",
             "|---|---|---|---|---|---|---|---|"]
    for c in res["configurations"]:
        for r in c["runs"]:
            t = r["timing"]
            mean = "-" if r["mean_duration_s"] is None else f"{r['mean_duration_s']:.2f}"
            comp = "not reached" if r["competence_min"] is None else f"{r['competence_min']:g}"
            lines.append(f"| {c['label']} | {r['seed']} | {', '.join(map(str, r['seeds'].values()))} | {mean} | "
                         f"{r['crashes']} | {comp} | {t['train_wall_s']:.1f} / {t['eval_wall_s']:.1f} | "
                         f"{t['sim_s'] / t['train_wall_s']:.0f}x |")
    return "\n".join(lines) + "\n"


def figures(res: dict, fig_dir: Path) -> list[Path]:
    """learning_curves.png (mean and 95 % band per configuration) and mean_duration.png (seeds, mean, CI, report)."""
    from matplotlib.figure import Figure

    from sim_bridge.reports.plots import save_png

    fig_dir = Path(fig_dir)
    fig_dir.mkdir(parents=True, exist_ok=True)
    sweep = res["sweep"]
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for c in res["configurations"]:
        xs = [p["minute"] for p in c["curve"]]
        mean = [p["crash_free_min"]["mean"] for p in c["curve"]]
        low = [_nan(p["crash_free_min"]["low"]) for p in c["curve"]]
        high = [_nan(p["crash_free_min"]["high"]) for p in c["curve"]]
        (line,) = ax.plot(xs, mean, marker="o", ms=3, label=f"{c['label']} ({len(c['seeds'])} seeds)")
        ax.fill_between(xs, low, high, color=line.get_color(), alpha=0.2)
    ax.set_title(f"Greedy policy during training: crash-free minutes of a {sweep['eval_minutes']:g}-min drive "
                 "(mean, 95 % CI)", fontsize=10)
    ax.set_xlabel("simulated training time (min)")
    ax.set_ylabel("crash-free drive (min)")
    ax.set_ylim(-0.2, sweep["eval_minutes"] + 0.5)
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    paths = [save_png(fig, fig_dir / "learning_curves.png", overwrite=True)]

    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for i, c in enumerate(res["configurations"]):
        seeds = [r["mean_duration_s"] for r in c["runs"] if r["mean_duration_s"] is not None]
        ax.scatter([i] * len(seeds), seeds, s=12, alpha=0.5, color="tab:blue")
        m = c["metrics"]["mean_duration_s"]
        if m["n"] and m["low"] is not None:
            err = [[m["mean"] - _nan(m["low"])], [_nan(m["high"]) - m["mean"]]]
            ax.errorbar([i + 0.15], [m["mean"]], yerr=err, fmt="o", color="black", capsize=4,
                        label="mean, 95 % CI" if i == 0 else None)
        ax.scatter([i + 0.3], [c["report"]["mean_duration"]], marker="*", s=80, color="tab:red",
                   label="the report (real car)" if i == 0 else None)
    ax.set_xticks(range(len(res["configurations"])), [c["label"] for c in res["configurations"]], fontsize=8)
    ax.set_ylabel("average crash-free duration (s)")
    ax.set_title("Table 1's metric over seeds (dots: one seed each)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    paths.append(save_png(fig, fig_dir / "mean_duration.png", overwrite=True))
    return paths


def write(out_dir: Path, res: dict, with_figures: bool = True) -> Path:
    """results.json, figures/ and table.md (rendered from the results alone)."""
    out_dir = Path(out_dir)
    res = _nulls(res)  # what results.json holds, so table.md is exactly what it renders
    atomic_write_bytes(out_dir / "results.json", json.dumps(res, indent=1, allow_nan=False).encode())
    paths = figures(res, out_dir / "figures") if with_figures else []
    text = [f"# qpicar sweep, {res['created']}", "", f"Command: `{res['command']}`", "",
            f"Machine: {res['machine']}; backend {res['backend']}, {res['workers']} workers; "
            f"wall time {res['wall_s']:.0f} s.", "", "## Table 1 over seeds", "", markdown(res), "",
            "## Runs", "", runs_markdown(res)]
    text += ["", "## Figures", ""] + [f"![{p.stem}]({p.relative_to(out_dir)})" for p in paths]
    atomic_write_bytes(out_dir / "table.md", ("\n".join(text) + "\n").encode())
    return out_dir / "table.md"


def _nulls(value):
    """NaN (no interval, no value) as JSON null: results.json stays strict JSON."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _nulls(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_nulls(v) for v in value]
    return value


README_BEGIN = "<!-- sweep: generated by python -m sim_bridge.sweep.summary from docs/results/sweep/results.json -->"
README_END = "<!-- sweep: end -->"


def readme_section(res: dict, sweep_dir: str) -> str:
    """The README's sweep section: the command, the tables of markdown() and the figures (links relative to it)."""
    figures = [f"![{name}]({sweep_dir}/figures/{name}.png)" for name in ("learning_curves", "mean_duration")]
    return "\n".join([f"`{res['command']}`, {res['created']} ({res['machine']}; {res['workers']} workers, "
                      f"{res['wall_s'] / 60:.0f} min of wall time); every run in [{sweep_dir}/table.md]"
                      f"({sweep_dir}/table.md), the numbers in [results.json]({sweep_dir}/results.json).", "",
                      markdown(res).rstrip("\n"), "", *figures])


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (1, 2):
        print("usage: python -m sim_bridge.sweep.summary RESULTS_JSON [README]", file=sys.stderr)
        return 2
    res = json.loads(Path(args[0]).read_text())
    if len(args) == 1:
        print(markdown(res), end="")
        return 0
    readme = Path(args[1])
    sweep_dir = Path(args[0]).resolve().parent.relative_to(readme.resolve().parent).as_posix()
    text = readme.read_text()
    updated = with_results(text, readme_section(res, sweep_dir), README_BEGIN, README_END)
    if updated != text:
        atomic_write_bytes(readme, updated.encode())
    return 0


if __name__ == "__main__":
    sys.exit(main())
