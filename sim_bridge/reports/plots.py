"""The report's figures from crash-log summaries: PNGs, no display needed (matplotlib's Figure, Agg canvas).

Figures 10 and 11 of the report: crashes in each ten- / five-minute window over training time, one line per
algorithm (log). Beside them, the crash-free duration of every episode with its running mean.
"""
import io
import os
from collections.abc import Mapping
from pathlib import Path

from matplotlib.figure import Figure

from qpicar_ros.core.atomic_io import atomic_write_bytes
from qpicar_ros.core.crash_stats import Summary

RUNNING_MEAN_EPISODES = 20
WINDOWS = {"crashes_per_10min.png": 600.0, "crashes_per_5min.png": 300.0}
DURATION_FIGURE = "crash_free_duration.png"


def crashes_per_window_figure(series: Mapping[str, Summary], window_s: float) -> Figure:
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for label, summary in series.items():
        # Complete windows only: a short last window would read as a sudden drop in crashes.
        counts = summary.crashes_per_window(window_s)[: int(summary.training_time // window_s)]
        # One point per window, at its end: "crashes in the window ending here".
        ends = [(k + 1) * window_s for k in range(len(counts))]
        ax.plot(ends, counts, marker="o", label=f"{label} ({summary.crashes} crashes)")
    minutes = f"{window_s / 60:g}"
    ax.set_title(f"Crashes in each {minutes}-minute window of training (complete windows)")
    ax.set_xlabel("training time (s)")
    ax.set_ylabel(f"crashes per {minutes} min")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def crash_free_duration_figure(series: Mapping[str, Summary]) -> Figure:
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    ax = fig.add_subplot()
    for label, summary in series.items():
        times, durations = summary.crash_times, summary.durations
        mean = "no crash" if not durations else f"mean {summary.mean_duration:.2f} s"
        (line,) = ax.plot(times, running_mean(durations, RUNNING_MEAN_EPISODES), label=f"{label} ({mean})")
        ax.scatter(times, durations, s=6, alpha=0.25, color=line.get_color())
    ax.set_title(f"Crash-free duration of each episode (dots) and its running mean over {RUNNING_MEAN_EPISODES}")
    ax.set_xlabel("training time at the crash (s)")
    ax.set_ylabel("crash-free duration (s, log scale)")
    # Log scale: a few long drives would otherwise flatten every other episode onto the axis.
    if any(d > 0 for summary in series.values() for d in summary.durations):
        ax.set_yscale("log")
    ax.set_xlim(left=0)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def running_mean(values, n: int) -> list[float]:
    """Mean of the last `n` values (fewer at the start) at every position."""
    out, total = [], 0.0
    for i, v in enumerate(values):
        total += v
        if i >= n:
            total -= values[i - n]
        out.append(total / min(i + 1, n))
    return out


def save_png(fig: Figure, path: str | os.PathLike, overwrite: bool = False) -> Path:
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists (use overwrite=True to replace it)")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def write_report_figures(series: Mapping[str, Summary], directory: str | os.PathLike,
                         overwrite: bool = False) -> list[Path]:
    """The three PNGs in `directory`; nothing is written when one exists and overwrite is False."""
    if not series:
        raise ValueError("no crash logs to plot")
    directory = Path(directory)
    names = [*WINDOWS, DURATION_FIGURE]
    existing = [str(directory / name) for name in names if (directory / name).exists()]
    if existing and not overwrite:
        raise FileExistsError(f"would overwrite {', '.join(existing)} (--overwrite / overwrite=True replaces them)")
    written = [save_png(crashes_per_window_figure(series, w), directory / name, overwrite=True)
               for name, w in WINDOWS.items()]
    written.append(save_png(crash_free_duration_figure(series), directory / DURATION_FIGURE, overwrite=True))
    return written
