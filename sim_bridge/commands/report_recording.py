"""`qpicar report --recording FILE.mcap [--plot DIR]`: a recorded run's path, crashes and trajectory figure."""
import sys
from pathlib import Path

from sim_bridge.reports.recording_reader import RecordingError, read_run


def report_recording(path: Path, plot_dir: Path | None, overwrite: bool) -> int:
    """Print the run's summary; with plot_dir write plot_dir/trajectory_<name>.png. Returns the exit code."""
    try:
        run = read_run(path)
    except (OSError, RecordingError) as err:
        print(f"qpicar report: {err}", file=sys.stderr)
        return 1
    span = run.poses[-1][0] - run.poses[0][0] if run.poses else 0.0
    print(f"{path}  (recording)\n  {len(run.poses)} poses over {span:.1f} s, {run.distance:.1f} m driven, "
          f"{len(run.crashes)} crashes")
    if plot_dir:
        from sim_bridge.reports.trajectory_plots import write_trajectory_figure

        try:
            written = write_trajectory_figure(Path(plot_dir) / f"trajectory_{path.stem}.png", run.poses, run.arena,
                                              run.crashes, overwrite=overwrite)
        except FileExistsError as err:
            print(f"qpicar report: {err}", file=sys.stderr)
            return 1
        print(f"figure: {written}")
    return 0
