"""Crash logs of the three formats -> the report's metrics, checked against numbers worked out by hand."""
import math
from pathlib import Path

import pytest

from qpicar_ros.core.crash_stats import (
    FORMAT_DQN,
    FORMAT_QPICAR,
    FORMAT_QTABLE,
    CrashLogError,
    Session,
    load_log,
    load_logs,
    session_from_crash_rows,
    summarize,
)
from qpicar_ros.core.crashlog import CrashLogWriter, CrashRow

# The original experiment's DQN (ReLU) log, committed whole (test/data/README.md).
RELU_LOG = Path(__file__).resolve().parent / "data" / "crash_log_dqn_relu.txt"

DQN_TWO_SESSIONS = """[
0,1000.00
1,1000.00,1004.00,4.00
2,1007.00,1017.00,10.00
3,1020.00,1021.00,1.00
]
[
0,5000.00
1,5000.50,5006.50,6.00
]
"""


def write(tmp_path: Path, text: str, name: str = "log.txt") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_dqn_log_sessions_durations_and_windows(tmp_path):
    sessions = load_log(write(tmp_path, DQN_TWO_SESSIONS))
    assert [s.name for s in sessions] == ["log.txt#1", "log.txt#2"]
    first, second = sessions
    assert first.source_format == FORMAT_DQN
    assert first.durations == pytest.approx([4.0, 10.0, 1.0])
    assert first.crash_times == pytest.approx([4.0, 17.0, 21.0])  # epoch end - session start
    assert first.training_time == pytest.approx(21.0)
    assert second.crash_times == pytest.approx([6.5])
    summary = summarize(sessions)
    assert summary.crashes == 4
    assert summary.mean_duration == pytest.approx((4 + 10 + 1 + 6) / 4)
    assert summary.training_time == pytest.approx(27.5)
    assert summary.uncounted_time == 0.0  # these logs end at their last crash
    # The second session continues the first's training clock: its crash is at 21 + 6.5.
    assert summary.crash_times == pytest.approx((4.0, 17.0, 21.0, 27.5))
    assert summary.crashes_per_window(10.0) == [1, 1, 2]  # [0,10) [10,20) [20,27.5]
    assert summary.crashes_per_window(5.0) == [1, 0, 0, 1, 1, 1]  # the crash at 27.5 ends the last window


def test_qtable_log_gaps_between_crashes(tmp_path):
    assert summarize(load_log(write(tmp_path, "[0.0]\n", "zero.txt"))).crashes_per_window(600.0) == [1]
    sessions = load_log(write(tmp_path, "[2.5, 4.0, 10.0]\n\n[3.0]\n[]\n"))
    assert [s.source_format for s in sessions] == [FORMAT_QTABLE] * 3
    assert sessions[0].durations == pytest.approx([2.5, 1.5, 6.0])  # first from the session start
    assert sessions[0].training_time == pytest.approx(10.0)
    assert sessions[2].durations == [] and sessions[2].training_time == 0.0
    summary = summarize(sessions)
    assert summary.crashes == 4
    assert summary.mean_duration == pytest.approx(13.0 / 4)
    assert summary.crashes_per_window(6.0) == [2, 1, 1]  # crash times 2.5 4 10 13 over 13 s


def test_qpicar_csv_log_and_a_restarted_clock_starts_a_session(tmp_path):
    path = tmp_path / "crash_log.csv"
    writer = CrashLogWriter(path)
    writer.append(2.0, 5.0)
    writer.append(8.0, 20.0)
    # A restarted run appends (numbering continues) with its simulated clock from 0 again.
    writer.append(1.0, 4.0)
    sessions = load_log(path)
    assert [s.source_format for s in sessions] == [FORMAT_QPICAR] * 2
    assert sessions[0].durations == pytest.approx([3.0, 12.0])
    assert sessions[0].crash_times == pytest.approx([3.0, 18.0])  # since the first episode's start
    assert sessions[0].training_time == pytest.approx(18.0)
    assert sessions[1].crash_times == pytest.approx([3.0])
    summary = summarize(sessions)
    assert (summary.crashes, summary.training_time) == (3, pytest.approx(21.0))
    assert summary.mean_duration == pytest.approx(6.0)


def test_header_only_csv_is_one_empty_session(tmp_path):
    path = tmp_path / "crash_log.csv"
    CrashLogWriter(path)
    summary = summarize(load_log(path))
    assert summary.crashes == 0 and math.isnan(summary.mean_duration) and summary.crashes_per_window(600) == []


def test_several_files_at_once(tmp_path):
    a = write(tmp_path, DQN_TWO_SESSIONS, "a.txt")
    b = write(tmp_path, "[1.0, 2.0]\n", "b.txt")
    sessions = load_logs([a, b])
    assert [s.name for s in sessions] == ["a.txt#1", "a.txt#2", "b.txt#1"]
    assert summarize(sessions).crashes == 6


def test_summarize_one_session_or_none():
    session = Session("x#1", [1.0, 3.0], [1.0, 5.0], 5.0)
    assert summarize(session).mean_duration == 2.0
    with pytest.raises(ValueError):
        summarize([])
    with pytest.raises(ValueError):
        summarize(session).crashes_per_window(0)


@pytest.mark.parametrize(
    ("text", "line", "reason"),
    [
        ("", 1, "empty file"),
        ("\n\n", 1, "empty file"),
        ("episode;start\n1;2\n", 1, "unknown crash-log format"),
        ("[\n0,1000.0\n1,1000.0,1004.0\n]\n", 3, "expected 4 fields"),  # truncated row
        ("[\n0,1000.0\n1,1000.0,10O4.0,4.0\n]\n", 3, "not a number: '10O4.0'"),
        ("[\n0,1000.0\n1,1000.0,nan,4.0\n]\n", 3, "not a number: 'nan'"),
        ("[\n0,1000.0\n2,1000.0,1004.0,4.0\n]\n", 3, "expected epoch 1"),
        ("[\n0,1000.0\n1,1000.0,1004.0,9.0\n]\n", 3, "does not match end - start"),
        ("[\n0,1000.0\n1,1000.0,1004.0,4.0\n", 3, "opened at line 1 is not closed"),  # file cut off
        ("[\n1,1000.0,1004.0,4.0\n]\n", 2, "first row must be '0,<unix start time>'"),
        ("[\n]\n", 2, "has no '0,<start time>' row"),
        ("[\n0,1000.0\n]\n1,2,3,4\n", 4, "expected '[' to open a session"),
        ("[1.0, 2.0]\n[3.0, 4.\n", 2, "truncated line"),
        ("[1.0, x2.0]\n", 1, "not a number: 'x2.0'"),
        ("[1.0, , 2.0]\n", 1, "not a number: ''"),
        ("[5.0, 2.0]\n", 1, "must not decrease"),
        ("# qpicar_ros crash log v1\nepisode,start_time,end_time,duration\n1,2.0,5.0\n", 3, "expected 4 fields"),
        ("# qpicar_ros crash log v1\nepisode,start_time,end_time,duration\n\n1,2.0,inf,inf\n", 4, "finite"),
        ("# qpicar_ros crash log v1\nepisode,start_time,end_time,duration\n1,2.0,x,3\n", 3, "not a number"),
    ],
)
def test_bad_logs_name_file_and_line(tmp_path, text, line, reason):
    path = write(tmp_path, text)
    with pytest.raises(CrashLogError) as err:
        load_log(path)
    assert str(err.value).startswith(f"{path}:{line}: ")
    assert reason in str(err.value)


def test_binary_file_is_refused(tmp_path):
    path = tmp_path / "log.bin"
    path.write_bytes(b"\xff\xfe\x00[")
    with pytest.raises(CrashLogError, match="not a text file"):
        load_log(path)


def test_original_relu_log_gives_table_1():
    sessions = load_log(RELU_LOG)
    summary = summarize(sessions)
    assert len(sessions) == 1
    assert summary.crashes == 158  # Table 1, DQN (ReLU)
    assert round(summary.mean_duration, 2) == 24.22
    assert sum(summary.crashes_per_window(600.0)) == 158


def test_session_from_rows_with_a_known_training_window():
    rows = [CrashRow(1, 0.5, 4.0, 3.5), CrashRow(2, 7.0, 9.0, 2.0)]
    session = session_from_crash_rows("run", rows, start_time=0.0, end_time=20.0)
    assert session.crash_times == pytest.approx([4.0, 9.0])
    assert session.training_time == 20.0  # the crash-free stretch after the last crash counts as training
    assert summarize(session).uncounted_time == pytest.approx(11.0)  # ... but is no episode
    assert summarize(session).crashes_per_window(10.0) == [2, 0]
    assert session_from_crash_rows("run", rows).training_time == pytest.approx(8.5)  # first start to last crash
    with pytest.raises(ValueError, match="outside"):
        session_from_crash_rows("run", rows, start_time=0.0, end_time=8.0)
