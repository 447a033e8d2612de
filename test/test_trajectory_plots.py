"""Trajectory pictures from a synthetic run: two drives (a reset in between), two crashes."""
import math

import pytest
from PIL import Image

from sim_bridge.reports.trajectory_plots import (
    Arena,
    drives,
    trajectory_figure,
    write_trajectory_animation,
    write_trajectory_figure,
)

ARENA = Arena(radius=0.725, circles=((0.3, 0.3, 0.05),), segments=((-0.4, 0.0, -0.4, 0.3),))


def synthetic_run():
    """A circle of radius 0.4 m for 20 s, then a reset to the other side and a straight drive for 5 s."""
    poses = [(0.25 * k, 0.4 * math.cos(0.05 * k), 0.4 * math.sin(0.05 * k), 0.05 * k + math.pi / 2)
             for k in range(80)]
    poses += [(20.0 + 0.25 * k, 0.2 + 0.02 * k, -0.4, 0.0) for k in range(20)]
    crashes = [(19.75, poses[79][1], poses[79][2]), (24.75, poses[-1][1], poses[-1][2])]
    return poses, crashes


def test_the_path_is_split_at_the_reset():
    poses, _ = synthetic_run()
    assert [len(run) for run in drives(poses)] == [80, 20]


def test_figure_shows_the_arena_the_path_and_each_crash(tmp_path):
    poses, crashes = synthetic_run()
    fig = trajectory_figure(poses, ARENA, crashes)
    ax = fig.axes[0]
    (lines,) = ax.collections  # one segment per step of each drive, none across the reset
    assert len(lines.get_segments()) == 79 + 19
    crash_line = [line for line in ax.get_lines() if line.get_label() == "crash (2)"][0]
    assert list(zip(crash_line.get_xdata(), crash_line.get_ydata(), strict=True)) == [c[1:] for c in crashes]
    assert len(ax.patches) == 2  # the wall and the pillar
    assert ax.get_xlim() == pytest.approx((-0.725 * 1.05, 0.725 * 1.05))
    path = write_trajectory_figure(tmp_path / "t.png", poses, ARENA, crashes)
    with Image.open(path) as image:
        assert image.format == "PNG" and image.size[0] > 300
    with pytest.raises(FileExistsError):
        write_trajectory_figure(path, poses)


def test_animation_is_a_gif_with_one_frame_per_pose_up_to_the_limit(tmp_path):
    poses, crashes = synthetic_run()
    path = write_trajectory_animation(tmp_path / "run.gif", poses, ARENA, crashes, max_frames=10)
    with Image.open(path) as image:
        assert image.format == "GIF" and image.is_animated
        assert image.n_frames == 10  # of 100 poses, evenly spread
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]  # no temporary file left
    with pytest.raises(FileExistsError):
        write_trajectory_animation(path, poses)
    small = write_trajectory_animation(tmp_path / "few.gif", poses[:6], None, max_frames=150)
    with Image.open(small) as image:
        assert image.n_frames == 6
