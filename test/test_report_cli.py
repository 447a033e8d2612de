"""`qpicar report`: printed metrics per log, the figures, and clear errors."""
from pathlib import Path

import pytest

from qpicar_ros.cli.main import main
from qpicar_ros.core.crashlog import CrashLogWriter

RELU_LOG = Path(__file__).resolve().parent / "data" / "crash_log_dqn_relu.txt"  # the original log (data/README.md)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def three_logs(tmp_path: Path) -> list[Path]:
    dqn = tmp_path / "dqn.txt"
    # Durations 100, 300, 50 s; crashes at 100, 700 (= 1000 + 700 - 1000) and 1000 s.
    dqn.write_text("[\n0,1000.0\n1,1000.0,1100.0,100.0\n2,1400.0,1700.0,300.0\n3,1950.0,2000.0,50.0\n]\n")
    qtable = tmp_path / "qtable.txt"
    qtable.write_text("[10.0, 20.0, 400.0, 650.0]\n")  # gaps 10, 10, 380, 250 -> mean 162.5
    csv = tmp_path / "crash_log.csv"
    writer = CrashLogWriter(csv)
    writer.append(0.0, 30.0)
    writer.append(33.0, 333.0)  # durations 30, 300 -> mean 165; crashes at 30 and 333 s
    return [dqn, qtable, csv]


def test_report_prints_the_metrics_of_each_format(tmp_path, capsys):
    assert main(["report", *map(str, three_logs(tmp_path))]) == 0
    out = capsys.readouterr().out
    dqn, qtable, csv = out.split("\n" + str(tmp_path))
    assert "original DQN log, 1 session" in dqn
    assert "average crash-free duration  150.00 s over 3 episodes" in dqn
    assert "total crashes                3" in dqn
    assert "training time                1000.0 s (16.7 min)" in dqn
    assert "crashes per 10 min           1 2  (last window 400 s)" in dqn  # 100 | 700, 1000
    assert "crashes per 5 min            1 0 1 1  (last window 100 s)" in dqn  # 100 | - | 700 | 1000
    assert "original Q-table log" in qtable and "162.50 s over 4 episodes" in qtable
    assert "crashes per 10 min           3 1  (last window 50 s)" in qtable
    assert "qpicar_ros crash log" in csv and "165.00 s over 2 episodes" in csv
    assert "training time                333.0 s (5.5 min)" in csv
    assert "crashes per 10 min           2  (last window 333 s)" in csv
    assert "crashes per 5 min            1 1  (last window 33 s)" in csv


def test_report_plots_and_never_overwrites_silently(tmp_path, capsys):
    logs = [str(p) for p in three_logs(tmp_path)]
    figures = tmp_path / "figures"
    assert main(["report", *logs, "--plot", str(figures), "--label", "DQN", "--label", "Q", "--label", "ours"]) == 0
    pngs = sorted(figures.iterdir())
    assert [p.name for p in pngs] == ["crash_free_duration.png", "crashes_per_10min.png", "crashes_per_5min.png"]
    assert all(p.read_bytes().startswith(PNG_MAGIC) and p.stat().st_size > 10_000 for p in pngs)
    before = {p: p.stat().st_mtime_ns for p in pngs}
    assert main(["report", *logs, "--plot", str(figures)]) == 1
    assert "would overwrite" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in pngs} == before
    assert main(["report", *logs, "--plot", str(figures), "--overwrite"]) == 0


def test_report_errors_name_file_and_line(tmp_path, capsys):
    good, bad = tmp_path / "good.txt", tmp_path / "bad.txt"
    good.write_text("[1.0]\n")
    bad.write_text("[\n0,1000.0\n1,1000.0,1004.0,four\n]\n")
    assert main(["report", str(good), str(bad)]) == 1
    assert f"{bad}:3: not a number: 'four'" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing.txt")]) == 1
    assert "no such file" in capsys.readouterr().err
    assert main(["report", str(good), "--label", "a", "--label", "b"]) == 2


def test_report_on_the_original_relu_log(capsys):
    assert main(["report", str(RELU_LOG)]) == 0
    out = capsys.readouterr().out
    assert "average crash-free duration  24.22 s over 158 episodes" in out
    assert "total crashes                158" in out


def test_figures_of_a_run_without_a_crash_and_the_running_mean(tmp_path):
    from qpicar_ros.core.crash_stats import Session, summarize
    from sim_bridge.reports.plots import running_mean, write_report_figures

    assert running_mean([2.0, 4.0, 6.0, 8.0], 2) == [2.0, 3.0, 5.0, 7.0]
    clean = summarize(Session("greedy#1", [], [], 600.0))
    written = write_report_figures({"greedy": clean}, tmp_path)
    assert len(written) == 3 and all(p.read_bytes().startswith(PNG_MAGIC) for p in written)
    with pytest.raises(ValueError):
        write_report_figures({}, tmp_path / "none")
