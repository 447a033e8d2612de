"""This project's crash log: one CSV row per episode, appended durably (msg_notes/crash_log.md)."""
import os
from dataclasses import dataclass
from pathlib import Path

from qpicar_ros.atomic_io import append_line_durable

MAGIC = "# qpicar_ros crash log v1"
HEADER = "episode,start_time,end_time,duration"


@dataclass(frozen=True)
class CrashRow:
    episode: int
    start_time: float  # ROS time the episode started (end of the previous recovery), s
    end_time: float  # ROS time of the crash, s
    duration: float  # end_time - start_time, s

    def to_csv(self) -> str:
        return f"{self.episode},{self.start_time:.3f},{self.end_time:.3f},{self.duration:.3f}"


class CrashLogError(ValueError):
    """A crash log that cannot be read; the message names the file and line."""


def is_crash_log(first_line: str) -> bool:
    return first_line.startswith(MAGIC)


def read_crash_log(path: str | os.PathLike) -> list[CrashRow]:
    """Every row of a crash log, checked: a bad row raises CrashLogError naming file and line."""
    path = Path(path)
    lines = path.read_text().splitlines()
    if not lines or not is_crash_log(lines[0]):
        raise CrashLogError(f"{path}:1: not a qpicar_ros crash log (first line must start with '{MAGIC}')")
    if len(lines) < 2 or lines[1].strip() != HEADER:
        raise CrashLogError(f"{path}:2: expected the header '{HEADER}'")
    rows = []
    for lineno, line in enumerate(lines[2:], start=3):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != 4:
            raise CrashLogError(f"{path}:{lineno}: expected 4 fields ({HEADER}), got {len(cells)}: {line!r}")
        try:
            row = CrashRow(int(cells[0]), float(cells[1]), float(cells[2]), float(cells[3]))
        except ValueError as err:
            raise CrashLogError(f"{path}:{lineno}: not a number in {line!r} ({err})") from None
        rows.append(row)
    return rows


class CrashLogWriter:
    """Appends rows to a crash log; a restarted writer continues the episode numbering."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        if self.path.exists() and self.path.stat().st_size > 0:
            rows = read_crash_log(self.path)
            self.last_episode = rows[-1].episode if rows else 0
        else:
            append_line_durable(self.path, f"{MAGIC}: one row per episode; times in ROS seconds\n{HEADER}")
            self.last_episode = 0

    def append(self, start_time: float, end_time: float, episode: int | None = None) -> CrashRow:
        """Append the next row (numbered `episode`, default the last one + 1) and sync it to disk."""
        episode = self.last_episode + 1 if episode is None else episode
        if episode <= self.last_episode:
            raise ValueError(f"{self.path}: episode {episode} is not after the last one, {self.last_episode}")
        row = CrashRow(episode, start_time, end_time, end_time - start_time)
        append_line_durable(self.path, row.to_csv())
        self.last_episode = row.episode
        return row
