"""This project's crash log: one CSV row per episode, appended durably (msg_notes/crash_log.md)."""
import os
import weakref
from dataclasses import dataclass
from pathlib import Path

from qpicar_ros.core import unsaved
from qpicar_ros.core.atomic_io import append_line_durable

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
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError as err:
        raise CrashLogError(f"{path}: not a text file (byte {err.start} is not UTF-8): not a crash log") from None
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


class CrashLogWriteError(OSError):
    """Rows that could not be written; they stay in the writer's memory and go out with the next write."""


_writers: "weakref.WeakSet[CrashLogWriter]" = weakref.WeakSet()


class CrashLogWriter:
    """Appends rows to a crash log; a restarted writer continues the episode numbering.

    A row that cannot be written (read-only mount, full disk) is kept in `pending` and written, in
    order, before the next row or by `flush()`; `write_failures` counts failed attempts. Both are
    what a node's diagnostics show (msg_notes/faults.md), and node_runner makes a node whose rows are
    still pending at exit end with code 1.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.pending: list[str] = []  # lines not on disk yet, oldest first
        self.write_failures = 0  # failed write attempts (each one is retried with the next row)
        self.rows_written = 0
        self._newline_missing = False
        if self.path.exists() and self.path.stat().st_size > 0:
            rows = read_crash_log(self.path)
            self.last_episode = rows[-1].episode if rows else 0
            # A last line without its newline (an editor, a copy cut short): the next row must not join it.
            with open(self.path, "rb") as f:
                f.seek(-1, os.SEEK_END)
                self._newline_missing = f.read(1) != b"\n"
        else:
            self.last_episode = 0
            try:
                append_line_durable(self.path, f"{MAGIC}: one row per episode; times in ROS seconds\n{HEADER}\n")
            except OSError as err:  # a log that cannot even be created refuses the start, in one line naming it
                # (as a pending header it read "[Errno 30] crash log …: 0 row(s) not written, kept in memory")
                raise OSError(err.errno, f"{err.strerror}: the crash log cannot be created; give crash_log:= a "
                              "writable file (or QPICAR_DATA_DIR a writable folder)", str(self.path)) from err
        _writers.add(self)

    @property
    def pending_rows(self) -> int:
        """Rows kept in memory because writing them failed."""
        return sum(1 for line in self.pending if not line.startswith(MAGIC))

    def append(self, start_time: float, end_time: float, episode: int | None = None) -> CrashRow:
        """Append the next row (numbered `episode`, default the last one + 1) and sync it to disk.

        Raises CrashLogWriteError when it cannot be written; the row is kept and retried (see the class).
        """
        episode = self.last_episode + 1 if episode is None else episode
        if episode <= self.last_episode:
            raise ValueError(f"{self.path}: episode {episode} is not after the last one, {self.last_episode}")
        row = CrashRow(episode, start_time, end_time, end_time - start_time)
        self.pending.append(row.to_csv())
        self.last_episode = row.episode
        self.flush()
        return row

    def flush(self) -> None:
        """Write every pending line in one append; CrashLogWriteError (they stay pending) if that fails."""
        if not self.pending:
            return
        text = ("\n" if self._newline_missing else "") + "\n".join(self.pending) + "\n"
        try:
            append_line_durable(self.path, text)
        except OSError as err:
            self.write_failures += 1
            reason = f"{self.pending_rows} row(s) not written, kept in memory and retried ({err})"
            unsaved.mark(self.path, reason)
            raise CrashLogWriteError(err.errno, f"crash log {self.path}: {reason}") from err
        self.rows_written += self.pending_rows
        self.pending.clear()
        self._newline_missing = False
        unsaved.clear(self.path)


def flush_all() -> None:
    """Retry the pending rows of every live writer of this process (node_runner calls it at exit)."""
    for writer in list(_writers):
        try:
            writer.flush()
        except OSError:
            pass  # still marked in `unsaved`: the exit code says so
