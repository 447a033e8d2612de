"""Pictures of where the car drove: the arena, the path, the crash points; and an animated GIF of a run.

    arena = Arena(radius=0.725)                                          # + circles / segments (m) if any
    write_trajectory_figure("trajectory.png", poses, arena, crashes)     # poses: [(t, x, y, yaw)], crashes: [(t, x, y)]
    write_trajectory_animation("run.gif", poses, arena, crashes)

No ROS and no display: matplotlib's Figure on the Agg canvas, the GIF by matplotlib.animation's PillowWriter.
Positions are in the arena's frame (`odom`: the centre is the origin, x/y in m). Both files are written under
a temporary name and renamed (qpicar_ros.core.atomic_io); an existing file is kept unless overwrite=True.
The path is split where it jumps (a reset moves the car without driving), so no line crosses the arena.
"""
import io
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

from qpicar_ros.core.atomic_io import atomic_write_bytes, publish_file

JUMP_M = 0.2  # consecutive poses further apart than this are not one drive


@dataclass(frozen=True)
class Arena:
    radius: float  # m, the circular wall's inner radius
    circles: tuple[tuple[float, float, float], ...] = ()  # (x, y, r) pillars, m
    segments: tuple[tuple[float, float, float, float], ...] = ()  # (x1, y1, x2, y2) walls, m


def _draw_arena(ax, arena: Arena | None) -> None:
    # matplotlib is imported where a figure is drawn, not with this module: recording_reader, and so every qpicar
    # command, imports it (1 s each).
    from matplotlib.patches import Circle

    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.2)
    if arena is None:
        return
    ax.add_patch(Circle((0.0, 0.0), arena.radius, fill=False, lw=2.0, color="0.2"))
    for x, y, r in arena.circles:
        ax.add_patch(Circle((x, y), r, color="saddlebrown", alpha=0.7))
    for x1, y1, x2, y2 in arena.segments:
        ax.plot([x1, x2], [y1, y2], color="saddlebrown", lw=3.0)
    lim = arena.radius * 1.05
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)


def drives(poses: Sequence) -> list[list]:
    """The poses split into continuous drives (a jump of more than JUMP_M starts a new one)."""
    runs = []
    for pose in poses:
        if runs and math.dist(runs[-1][-1][1:3], pose[1:3]) <= JUMP_M:
            runs[-1].append(pose)
        else:
            runs.append([pose])
    return runs


def trajectory_figure(poses: Sequence, arena: Arena | None = None, crashes: Sequence = (), title: str = "") -> "Figure":
    """The arena, the path coloured by time (a colour bar gives the seconds) and the crash points (red crosses)."""
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 5.5), layout="constrained")
    ax = fig.add_subplot()
    _draw_arena(ax, arena)
    segments, times = [], []
    for run in drives(poses):
        for a, b in zip(run, run[1:], strict=False):
            segments.append((a[1:3], b[1:3]))
            times.append(a[0])
    if segments:
        lines = LineCollection(segments, array=times, cmap="viridis", linewidths=0.8)
        ax.add_collection(lines)
        fig.colorbar(lines, ax=ax, label="time (s)", shrink=0.8)
        ax.autoscale_view()
    if poses:
        ax.plot(poses[0][1], poses[0][2], "o", color="green", label="start")
    if crashes:
        ax.plot([c[1] for c in crashes], [c[2] for c in crashes], "x", color="red", ms=8, mew=2,
                label=f"crash ({len(crashes)})")
    duration = (poses[-1][0] - poses[0][0]) if poses else 0.0
    ax.set_title(title or f"Path over {duration:.0f} s, crashes marked")
    if poses or crashes:
        ax.legend(loc="upper right")
    return fig


def write_trajectory_figure(path, poses, arena=None, crashes=(), title: str = "", overwrite: bool = False) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists: not overwritten")
    fig = trajectory_figure(poses, arena, crashes, title)
    buf = io.BytesIO()
    FigureCanvasAgg(fig).print_png(buf)
    atomic_write_bytes(path, buf.getvalue())
    return path


def car_corners(x: float, y: float, yaw: float, length: float, width: float) -> list[tuple[float, float]]:
    c, s = math.cos(yaw), math.sin(yaw)
    local = ((length / 2, width / 2), (-length / 2, width / 2), (-length / 2, -width / 2), (length / 2, -width / 2))
    return [(x + c * u - s * v, y + s * u + c * v) for u, v in local]


def write_trajectory_animation(path, poses: Sequence, arena: Arena | None = None, crashes: Sequence = (),
                               fps: int = 15, max_frames: int = 150, car_size=(0.25, 0.16), trail_s: float = 20.0,
                               overwrite: bool = False) -> Path:
    """An animated GIF of the run: the car (a rectangle) moving, its last `trail_s` seconds of path, each crash
    marked from the moment it happens. min(len(poses), max_frames) frames, evenly spread over the poses."""
    from matplotlib.animation import FuncAnimation
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists: not overwritten")
    if not poses:
        raise ValueError("no poses to animate")
    fig = Figure(figsize=(4.5, 4.5), dpi=80)  # fixed margins: a layout engine would re-run on every frame
    fig.subplots_adjust(left=0.17, right=0.97, bottom=0.12, top=0.92)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _draw_arena(ax, arena)
    if arena is None:
        xs, ys = [p[1] for p in poses], [p[2] for p in poses]
        ax.set_xlim(min(xs) - 0.2, max(xs) + 0.2)
        ax.set_ylim(min(ys) - 0.2, max(ys) + 0.2)
    (trail,) = ax.plot([], [], lw=1.0, color="tab:blue")
    (marks,) = ax.plot([], [], "x", color="red", ms=8, mew=2)
    car = ax.add_patch(Polygon(car_corners(*poses[0][1:4], *car_size), closed=True, color="tab:blue", alpha=0.8))
    label = ax.set_title("")
    frames = _spread_frames(len(poses), max_frames)

    def draw(i):
        t, x, y, yaw = poses[i][:4]
        recent = [p for p in poses[: i + 1] if p[0] >= t - trail_s]
        run = drives(recent)[-1]  # no line across a reset
        trail.set_data([p[1] for p in run], [p[2] for p in run])
        done = [c for c in crashes if c[0] <= t]
        marks.set_data([c[1] for c in done], [c[2] for c in done])
        car.set_xy(car_corners(x, y, yaw, *car_size))
        label.set_text(f"t = {t - poses[0][0]:.1f} s, crashes: {len(done)}")
        return trail, marks, car, label

    _save_gif(FuncAnimation(fig, draw, frames=frames, blit=False), path, fps, overwrite)
    return path


def _spread_frames(n: int, max_frames: int) -> list[int]:
    """At most max(2, max_frames) pose indices, evenly spread, the first and the last included (the run's end,
    often its last crash, is shown)."""
    max_frames = max(2, max_frames)
    return list(range(n)) if n <= max_frames else sorted({round(i * (n - 1) / (max_frames - 1))
                                                          for i in range(max_frames)})


def _save_gif(animation, path: Path, fps: int, overwrite: bool) -> None:
    """Render to a temporary file beside `path`, then publish it there (never a half-written GIF at `path`)."""
    from matplotlib.animation import PillowWriter

    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".gif", dir=path.parent)
    os.close(fd)
    try:
        animation.save(tmp, writer=PillowWriter(fps=fps))
        os.chmod(tmp, 0o644)
        publish_file(tmp, path, overwrite)
    except FileExistsError:
        raise  # the path appeared meanwhile: the animation stays under its temporary name (publish_file says so)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
