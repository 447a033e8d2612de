"""Crash logs in, the report's metrics out (no ROS; msg_notes/report.md).

Three formats, detected from the first non-blank line:
  this project's CSV   (qpicar_ros/core/crashlog.py; first line '# qpicar_ros crash log v1')
  the original DQN log (sessions between '[' and ']' lines; '0,<unix start>', then '<epoch>,<start>,<end>,<duration>')
  the original Q-table log (one Python-style list of crash times, s since session start, per line)

Every session becomes a Session: crash-free duration per episode, crash times since the session start, and the
training time it covers. Anything that does not parse exactly raises CrashLogError naming the file and line.
"""
import math
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from qpicar_ros.core.crashlog import CrashLogError, CrashRow, is_crash_log, read_crash_log

FORMAT_QPICAR, FORMAT_DQN, FORMAT_QTABLE = "qpicar", "dqn", "qtable"

# The original DQN logs print unix times with two decimals, so `end - start` and the
# printed duration differ by up to 0.01 s; more than this means the row is corrupt.
DURATION_TOLERANCE = 0.02  # s

# A plain decimal number, as Python 2 printed them: no 'nan', 'inf', '1_000' or hex that float() would accept.
_NUMBER = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")


@dataclass(frozen=True)
class Session:
    name: str  # "<file>#<session index from 1>"
    durations: list[float]  # crash-free seconds of each episode, in order
    crash_times: list[float]  # seconds since the session start of each crash, in order
    training_time: float  # seconds the session covers: from its start to its last crash, unless known better
    source_format: str = FORMAT_QPICAR


@dataclass(frozen=True)
class Summary:
    mean_duration: float  # mean crash-free duration over every episode of every session, s (NaN: no episode)
    crashes: int
    training_time: float  # s, the sessions' training times added up
    crash_times: tuple[float, ...]  # on one training clock: each session starts where the previous one ended
    durations: tuple[float, ...]
    sessions: int
    # Crash-free driving after each session's last crash: no episode of the report's metric counts it.
    uncounted_time: float = 0.0

    def crashes_per_window(self, window_s: float) -> list[int]:
        """Crashes in each window [k w, (k+1) w) of training time; the last window may be shorter than w."""
        if not window_s > 0:
            raise ValueError(f"window must be positive, got {window_s}")
        # At least one window when there is a crash: a log whose only crash is at time 0 covers 0 s.
        n_windows = max(math.ceil(self.training_time / window_s), 1 if self.crash_times else 0)
        counts = [0] * n_windows
        for t in self.crash_times:
            # A crash exactly at the end of training belongs to the last window, not a new empty one.
            counts[min(int(t // window_s), n_windows - 1)] += 1
        return counts


def summarize(sessions: Session | Iterable[Session]) -> Summary:
    """The report's metrics over one session or several trained one after another."""
    sessions = [sessions] if isinstance(sessions, Session) else list(sessions)
    if not sessions:
        raise ValueError("summarize needs at least one session")
    crash_times, durations, offset, uncounted = [], [], 0.0, 0.0
    for session in sessions:
        crash_times.extend(offset + t for t in session.crash_times)
        durations.extend(session.durations)
        offset += session.training_time
        uncounted += session.training_time - (session.crash_times[-1] if session.crash_times else 0.0)
    mean = sum(durations) / len(durations) if durations else math.nan
    return Summary(mean, len(crash_times), offset, tuple(crash_times), tuple(durations), len(sessions), uncounted)


def load_logs(paths: Iterable[str | os.PathLike]) -> list[Session]:
    return [session for path in paths for session in load_log(path)]


def load_log(path: str | os.PathLike) -> list[Session]:
    """Every session in one crash log of any of the three formats."""
    path = Path(path)
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise CrashLogError(f"{path}:1: not a text file") from None
    lines = text.splitlines()
    first = next((i for i, line in enumerate(lines) if line.strip()), None)
    if first is None:
        raise CrashLogError(f"{path}:1: empty file, no crash log")
    head = lines[first].strip()
    if is_crash_log(head):
        return _load_qpicar(path, lines)
    if head == "[":
        return _load_dqn(path, lines)
    if head.startswith("["):
        return _load_qtable(path, lines)
    raise CrashLogError(
        f"{path}:{first + 1}: unknown crash-log format: expected a qpicar_ros crash log, '[' (original DQN log) "
        f"or a list of crash times (original Q-table log), got {head[:60]!r}"
    )


def session_from_crash_rows(name: str, rows: Sequence[CrashRow], start_time: float | None = None,
                            end_time: float | None = None) -> Session:
    """One session of this project's log, from `start_time` (default: its first episode's start) to `end_time`.

    A log does not record when training stopped: by default the session ends at its last crash. A caller
    that knows (the experiment ran the clock to t_end) passes it, so the last crash-free stretch counts too.
    """
    start = start_time if start_time is not None else (rows[0].start_time if rows else 0.0)
    crash_times = [row.end_time - start for row in rows]
    training_time = crash_times[-1] if rows else 0.0
    if end_time is not None:
        if end_time - start < training_time or (rows and rows[0].start_time < start):
            raise ValueError(f"{name}: episodes outside [{start}, {end_time}]")
        training_time = end_time - start
    return Session(name, [row.duration for row in rows], crash_times, training_time)


def _load_qpicar(path: Path, lines: list[str]) -> list[Session]:
    rows = read_crash_log(path)
    # read_crash_log skips blank lines; map each row back to its line for the messages below.
    row_lines = [i for i, line in enumerate(lines[2:], start=3) if line.strip()]
    sessions, current = [], []
    for row, lineno in zip(rows, row_lines, strict=True):
        where = f"{path}:{lineno}"
        if not all(math.isfinite(v) for v in (row.start_time, row.end_time, row.duration)):
            raise CrashLogError(f"{where}: times must be finite numbers")
        _check_episode(where, row.start_time, row.end_time, row.duration)
        # A restarted run (simulated clock from 0 again) appends to the same file: its first episode
        # starts before the previous one ended, and starts a new session.
        if current and row.start_time < current[-1].end_time:
            sessions.append(current)
            current = []
        current.append(row)
    if current or not sessions:
        sessions.append(current)
    return [session_from_crash_rows(f"{path.name}#{k}", s) for k, s in enumerate(sessions, start=1)]


def _load_dqn(path: Path, lines: list[str]) -> list[Session]:
    sessions = []
    open_line = None  # line of the '[' of the session being read
    start = prev_end = 0.0
    durations, crash_times = [], []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        where = f"{path}:{lineno}"
        if not line:
            continue
        if open_line is None:
            if line != "[":
                raise CrashLogError(f"{where}: expected '[' to open a session, got {line[:60]!r}")
            open_line, start = lineno, None
            durations, crash_times = [], []
            continue
        if line == "]":
            if start is None:
                raise CrashLogError(f"{where}: session opened at line {open_line} has no '0,<start time>' row")
            training_time = crash_times[-1] if crash_times else 0.0
            sessions.append(Session(f"{path.name}#{len(sessions) + 1}", durations, crash_times, training_time,
                                    FORMAT_DQN))
            open_line = None
            continue
        cells = line.split(",")
        if start is None:
            if len(cells) != 2 or cells[0].strip() != "0":
                raise CrashLogError(f"{where}: a session's first row must be '0,<unix start time>', got {line!r}")
            start = prev_end = _number(cells[1], where)
            continue
        if len(cells) != 4:
            raise CrashLogError(f"{where}: expected 4 fields (epoch,start,end,duration), got {len(cells)}: {line!r}")
        epoch = cells[0].strip()
        if epoch != str(len(durations) + 1):
            raise CrashLogError(f"{where}: expected epoch {len(durations) + 1}, got {epoch!r}")
        begin, end, duration = (_number(c, where) for c in cells[1:])
        if begin < prev_end:
            raise CrashLogError(f"{where}: epoch starts at {begin} before the previous one ended at {prev_end}")
        _check_episode(where, begin, end, duration)
        durations.append(duration)
        crash_times.append(end - start)
        prev_end = end
    if open_line is not None:
        raise CrashLogError(f"{path}:{len(lines)}: session opened at line {open_line} is not closed by ']' "
                            "(truncated file?)")
    return sessions


def _load_qtable(path: Path, lines: list[str]) -> list[Session]:
    """One session per line; a crash-free duration is the gap since the previous crash (or the session start).

    The format has no recovery end times, so these gaps include the recovery; see msg_notes/report.md.
    """
    sessions = []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        where = f"{path}:{lineno}"
        if not line:
            continue
        if not (line.startswith("[") and line.endswith("]")):
            raise CrashLogError(f"{where}: expected a list of crash times '[t1, t2, ...]', got {line[:60]!r}"
                                + (" (truncated line?)" if line.startswith("[") else ""))
        inner = line[1:-1].strip()
        crash_times = [_number(cell, where) for cell in inner.split(",")] if inner else []
        previous, durations = 0.0, []
        for t in crash_times:
            if t < previous:
                raise CrashLogError(f"{where}: crash times must not decrease or be negative, got {t} after {previous}")
            durations.append(t - previous)
            previous = t
        sessions.append(Session(f"{path.name}#{len(sessions) + 1}", durations, crash_times,
                                crash_times[-1] if crash_times else 0.0, FORMAT_QTABLE))
    return sessions


def _check_episode(where: str, start: float, end: float, duration: float) -> None:
    if end < start or duration < 0:
        raise CrashLogError(f"{where}: an episode must end after it starts (start {start}, end {end}, "
                            f"duration {duration})")
    if abs(end - start - duration) > DURATION_TOLERANCE:
        raise CrashLogError(f"{where}: duration {duration} does not match end - start = {end - start:.3f}")


def _number(cell: str, where: str) -> float:
    text = cell.strip()
    if not _NUMBER.fullmatch(text):
        raise CrashLogError(f"{where}: not a number: {text[:40]!r}")
    return float(text)
