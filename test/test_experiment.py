"""`qpicar experiment`: rows, results folder, ROS path end to end, and headless/ROS agreement."""
import json
import math

import pytest
from gym_replay import gym_replay, headless_decisions

from qpicar_ros.cli import main as cli
from qpicar_ros.core.crashlog import read_crash_log
from sim_bridge.experiment import node_overrides, report_specs, run_experiment, train
from sim_bridge.reports.results_report import REPORT_TABLE1

SHORT_ROWS = ("qtable", "dqn_relu")


def test_the_rows_are_the_reports_three_plus_modern_with_their_own_seeds():
    specs = report_specs(120, 75, seed=5)
    assert [s.name for s in specs] == ["qtable", "dqn_relu", "dqn_softplus", "dqn_modern"]
    assert [s.minutes for s in specs] == [120, 75, 75, 75]
    assert specs[2].agent == {"algorithm": "dqn", "dqn_mode": "thesis", "activation": "softplus",
                              "reward": "original"}
    assert len({seed for s in specs for seed in s.seeds.values()}) == 3 * len(specs)
    assert [s.name for s in report_specs(1, 1, only=("dqn_relu",))] == ["dqn_relu"]
    with pytest.raises(ValueError, match="unknown rows"):
        report_specs(1, 1, only=("dqn_sigmoid",))


def assert_results_folder(out, rows, eval_runs):
    for name in ("command.txt", "table.md", "results.json", "figures/crashes_per_10min.png",
                 "figures/crashes_per_5min.png", "figures/crash_free_duration.png"):
        assert (out / name).is_file(), name
    record = json.loads((out / "results.json").read_text())
    assert [r["name"] for r in record["runs"]] == list(rows)
    for run in record["runs"]:
        assert (out / run["crash_log"]).is_file() and (out / run["checkpoint"]).is_file()
        assert run["crashes"] == len([r for r in read_crash_log(out / run["crash_log"])
                                      if r.end_time <= run["minutes"] * 60])
        assert run["sim_time_s"] >= run["minutes"] * 60 - 0.05 and run["peak_rss_mb"] > 0
    learners = [e for e in record["evaluation"] if not e["baseline"]]
    assert [e["name"] for e in learners] == list(rows)
    assert [len(e["crashes"]) for e in learners] == [eval_runs] * len(rows)
    assert [e["name"] for e in record["evaluation"] if e["baseline"]] == ["random", "full_left", "reactive"]
    table = (out / "table.md").read_text()
    assert f"| {REPORT_TABLE1['qtable'].mean_duration}" in table.replace(": report", "")
    assert "DQN (ReLU): report" in table and "DQN (ReLU): ours" in table and "Greedy evaluation" in table
    return record


def test_a_headless_experiment_writes_every_output_file(tmp_path):
    out = tmp_path / "results"
    specs = report_specs(0.5, 0.5, seed=3, only=SHORT_ROWS)
    result = run_experiment(specs, out, "test", path="headless", eval_runs=2, eval_minutes=0.25)
    record = assert_results_folder(out, SHORT_ROWS, 2)
    assert record["runs"][0]["path"] == "headless"
    assert result.table == (out / "table.md").read_text()
    # Results are never overwritten.
    with pytest.raises(FileExistsError):
        run_experiment(specs, out, "test", path="headless", eval_runs=0)


def test_the_command_refuses_bad_options_and_an_existing_results_folder(tmp_path, capsys):
    assert cli.main(["experiment", "--minutes-q", "0"]) == 2
    assert cli.main(["experiment", "--eval-runs", "-1"]) == 2
    assert cli.main(["experiment", "--rows", "nope"]) == 2
    assert cli.main(["experiment", "--profiles", "car,moon"]) == 2
    assert cli.main(["experiment", "--profiles", "car,car"]) == 2
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "table.md").write_text("earlier results\n")
    assert cli.main(["experiment", "--headless", "--out", str(tmp_path / "old"), "--minutes-q", "0.1"]) == 1
    assert (tmp_path / "old" / "table.md").read_text() == "earlier results\n"
    assert "never overwritten" in capsys.readouterr().err


def test_a_short_experiment_through_ros_writes_every_output_file(tmp_path, capsys):
    out = tmp_path / "results"
    code = cli.main(["experiment", "--out", str(out), "--rows", *SHORT_ROWS, "--minutes-q", "0.3",
                     "--minutes-dqn", "0.3", "--eval-runs", "1", "--eval-minutes", "0.2", "--no-progress"])
    assert code == 0
    record = assert_results_folder(out, SHORT_ROWS, 1)
    assert {r["path"] for r in record["runs"]} == {"ros"}
    assert all((out / r["name"] / "graph.log").is_file() for r in record["runs"])
    printed = capsys.readouterr().out
    assert "average duration of driving without a crash" in printed and str(out) in printed


def test_headless_and_the_ros_graph_in_one_executor_give_the_same_run(tmp_path):
    """Same row, same seeds: the nodes over DDS in one executor, the headless loop and the Gymnasium env (given the
    headless agent's actions) crash at the same times.

    Tolerance: none beyond the crash log's 1 ms rounding. Both paths run the same core classes on the
    same ticks, and one executor delivers each tick's messages in the same order every time.
    """
    (spec,) = report_specs(1.0, 1.0, seed=11, only=("dqn_relu",))
    ros = train(spec, tmp_path / "ros", "ros-single")
    headless = train(spec, tmp_path / "headless", "headless")
    assert ros.summary.crashes > 5
    assert read_crash_log(ros.crash_log) == read_crash_log(headless.crash_log)
    # The Gymnasium env, given the same parameters, seeds and the headless agent's actions, drives the same run.
    settings = node_overrides(spec, tmp_path / "gym")
    decisions = headless_decisions(settings, spec.minutes * 60.0)
    assert gym_replay(settings, decisions, tmp_path / "gym" / "gym_crash_log.csv") == decisions
    assert read_crash_log(tmp_path / "gym" / "gym_crash_log.csv") == read_crash_log(ros.crash_log)


def test_headless_and_the_ros_graph_as_processes_agree_statistically(tmp_path):
    """Processes deliver messages of different topics in any order, so runs differ from headless tick by tick;
    the statistics must not. Tolerance: 35 % on the crash count and on the mean crash-free duration, about
    three times the spread of either over seeds for a 2-minute Q-table run (headless, seeds 0-7: 19-21 crashes,
    2.3-3.0 s)."""
    (spec,) = report_specs(2.0, 2.0, seed=11, only=("qtable",))
    ros = train(spec, tmp_path / "ros", "ros")
    headless = train(spec, tmp_path / "headless", "headless")
    a, b = ros.summary, headless.summary
    assert b.crashes > 5
    assert math.isclose(a.crashes, b.crashes, rel_tol=0.35)
    assert math.isclose(a.mean_duration, b.mean_duration, rel_tol=0.35)


def test_the_core_reports_progress_through_callbacks_and_the_cli_draws_it(tmp_path):
    """The experiment reports RunProgress / EvalOutcome to its callbacks and prints nothing itself."""
    import io

    from sim_bridge.commands.progress import ProgressBar, print_evaluation

    reports, evals = [], []
    specs = report_specs(5.0, 5.0, seed=3, only=("qtable",))  # headless reports every 500 ticks (125 s)
    run_experiment(specs, tmp_path / "results", "test", path="headless", eval_runs=1, eval_minutes=0.25,
                   figures=False, progress=reports.append, on_eval=evals.append, baselines=[])
    assert {r.label for r in reports} == {"Q-table"} and [r.final for r in reports].count(True) == 1
    assert reports[-1].final and reports[-1].sim_time >= 300.0 - 0.05 and reports[-1].total_s == 300.0
    assert [r.sim_time for r in reports] == sorted(r.sim_time for r in reports) and len(reports) > 2
    assert [e.name for e in evals] == ["qtable"] and evals[0].runs == 1

    stream = io.StringIO()  # not a terminal: the first report, then at most one line per every_s, and the last
    bar = ProgressBar(stream, every_s=3600.0)
    for r in reports:
        bar.update(r)
    print_evaluation(evals[0], stream)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3 and lines[0].startswith("[          Q-table] |")
    assert f"crashes {reports[-1].crashes:4d}" in lines[1] and "5.00/5.0 sim min" in lines[1]
    assert lines[2].startswith("[    greedy qtable] 1 runs x 0.25 sim min")
