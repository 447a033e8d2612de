"""`qpicar report LOG... [--plot DIR]`: the report's Table 1 metrics and Figures 10-11 from crash logs;
`--recording FILE.mcap`: the trajectory figure of a recorded run."""
import argparse
import math
import sys
from pathlib import Path

from qpicar_ros.core.crash_stats import (
    FORMAT_DQN,
    FORMAT_QPICAR,
    FORMAT_QTABLE,
    CrashLogError,
    Summary,
    load_log,
    summarize,
)

FORMAT_NAMES = {FORMAT_QPICAR: "qpicar_ros crash log", FORMAT_DQN: "original DQN log",
                FORMAT_QTABLE: "original Q-table log"}
WINDOWS_S = (600.0, 300.0)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="Table 1 metrics and Figures 10-11 from crash logs (any of the three formats)",
        description="Per log: average crash-free duration, total crashes, training time and crashes per 10- and "
        "5-minute window (msg_notes/report.md). The format of each log is detected; a log may hold several sessions, "
        "which count as trained one after another.",
    )
    p.add_argument("logs", nargs="*", metavar="LOG", type=Path, help="crash log file")
    p.add_argument("--recording", action="append", default=[], type=Path, metavar="FILE.mcap",
                   help="a recording with sim/odom (qpicar record): its path and crashes; with --plot, "
                   "DIR/trajectory_<name>.png")
    p.add_argument("--plot", metavar="DIR", type=Path, help="write the figures as PNGs into DIR")
    p.add_argument("--label", action="append", default=[],
                   help="name of a log in the figures, once per LOG in order (default: the file name)")
    p.add_argument("--overwrite", action="store_true", help="replace existing PNGs in DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.logs and not args.recording:
        print("qpicar report: give a LOG or a --recording", file=sys.stderr)
        return 2
    from sim_bridge.commands.report_recording import report_recording  # mcap only when reading a recording

    for path in args.recording:
        if (code := report_recording(path, args.plot, args.overwrite)) != 0:
            return code
    if not args.logs:
        return 0
    if args.label and len(args.label) != len(args.logs):
        print(f"qpicar report: {len(args.label)} --label for {len(args.logs)} logs", file=sys.stderr)
        return 2
    labels = args.label or [path.stem for path in args.logs]
    if len(set(labels)) != len(labels):
        print(f"qpicar report: two logs share a label ({', '.join(labels)}); name them with --label", file=sys.stderr)
        return 2
    series = {}
    try:
        for label, path in zip(labels, args.logs, strict=True):
            if not path.is_file():
                raise CrashLogError(f"{path}: no such file")
            sessions = load_log(path)
            summary = summarize(sessions)
            print(format_log(path, sessions, summary))
            series[label] = summary
    except CrashLogError as err:
        print(f"qpicar report: {err}", file=sys.stderr)
        return 1
    if args.plot:
        from sim_bridge.reports.plots import write_report_figures  # matplotlib only when plotting

        try:
            written = write_report_figures(series, args.plot, overwrite=args.overwrite)
        except FileExistsError as err:
            print(f"qpicar report: {err}", file=sys.stderr)
            return 1
        print("figures: " + ", ".join(str(p) for p in written))
    return 0


def format_log(path: Path, sessions, summary: Summary) -> str:
    formats = ", ".join(sorted({FORMAT_NAMES[s.source_format] for s in sessions}))
    lines = [
        f"{path}  ({formats}, {len(sessions)} session{'s' if len(sessions) != 1 else ''})",
        f"  average crash-free duration  {format_duration(summary.mean_duration)} over {len(summary.durations)} "
        "episodes",
        f"  total crashes                {summary.crashes}",
        f"  training time                {summary.training_time:.1f} s ({summary.training_time / 60:.1f} min)",
    ]
    if summary.uncounted_time > 0.0:
        lines.append(f"  after the last crash         {summary.uncounted_time:.1f} s without a crash (not an episode)")
    for window in WINDOWS_S:
        counts = summary.crashes_per_window(window)
        rest = summary.training_time - (len(counts) - 1) * window
        partial = f"  (last window {rest:.0f} s)" if counts and rest < window - 1e-9 else ""
        label = f"crashes per {window / 60:g} min"
        lines.append(f"  {label:<29}{' '.join(map(str, counts)) or '-'}{partial}")
    if len(sessions) > 1:
        for session in sessions:
            s = summarize(session)
            lines.append(f"  session {session.name}: {s.crashes} crashes, mean {format_duration(s.mean_duration)}, "
                         f"{s.training_time:.1f} s")
    return "\n".join(lines)


def format_duration(seconds: float) -> str:
    return "n/a (no episode)" if math.isnan(seconds) else f"{seconds:.2f} s"
