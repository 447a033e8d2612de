"""`qpicar sweep`: the grid, identical runs on every backend and worker count, resume, curves, tables."""
import io
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict

import pytest

from qpicar_ros.cli import main as cli
from sim_bridge.sweep import summary
from sim_bridge.sweep.backends import LocalBackend, RayBackend
from sim_bridge.sweep.grid import Configuration, SweepError, SweepSpec, parse_seeds, spec_from_yaml
from sim_bridge.sweep.run import execute
from sim_bridge.sweep.scheduler import Progress, open_store, run_sweep

# 2 configurations x 3 seeds, tiny budgets: a Q-table and a thesis DQN, a greedy point every half minute.
TINY = SweepSpec((Configuration("qtable", "qtable", 1.5), Configuration("dqn_relu", "dqn_relu", 1.0)),
                 (0, 1, 2), curve_every_min=0.5, eval_minutes=0.5)


def results_of(outcome) -> dict:
    """(configuration, seed) -> the run's result: everything but where and how fast it ran."""
    return {(r["configuration"], r["seed"]): r["result"] for r in outcome.records}


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "one"
    return out, run_sweep(open_store(out, TINY), LocalBackend(1), progress=False)


def test_a_sweep_runs_every_configuration_on_every_seed_with_its_learning_curve(one_worker):
    out, outcome = one_worker
    assert sorted(outcome.executed) == sorted((c.name, s) for c, s in TINY.runs()) and not outcome.failed
    by_run = results_of(outcome)
    assert len(by_run) == 6
    for (name, seed), r in by_run.items():
        assert [p["minute"] for p in r["curve"]] == ([0, 0.5, 1.0, 1.5] if name == "qtable" else [0, 0.5, 1.0])
        assert all(0 < d <= 30.0 for p in r["curve"] for d in p["crash_free_s"])
        assert r["crashes"] == len(r["crash_times_s"]) > 0
        assert (out / "runs" / name / f"seed{seed}" / "crash_log.csv").is_file()
    # Each seed is its own run: the seeds do not all give the same crashes.
    assert len({tuple(by_run[("dqn_relu", s)]["crash_times_s"]) for s in TINY.seeds}) == 3


def test_two_local_workers_give_the_same_results_as_one(one_worker, tmp_path):
    outcome = run_sweep(open_store(tmp_path / "two", TINY), LocalBackend(2), progress=False)
    assert results_of(outcome) == results_of(one_worker[1])


def test_the_ray_backend_gives_the_same_results_as_local_workers(one_worker, tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install '.[ray]'; CI installs it)")
    outcome = run_sweep(open_store(tmp_path / "ray", TINY), RayBackend(workers=2), progress=False)
    assert results_of(outcome) == results_of(one_worker[1])
    assert {r["timing"]["host"] for r in outcome.records}  # ran in Ray's workers, recorded like the others


def test_training_results_are_the_same_with_and_without_a_learning_curve(tmp_path):
    runs = {}
    for every in (0.0, 0.5):
        spec = SweepSpec((Configuration("dqn_modern", "dqn_modern", 1.5),), (4,), curve_every_min=every,
                         eval_minutes=0.5)
        run_dir = tmp_path / f"every{every}"
        run_dir.mkdir()
        runs[every] = execute({"sweep": spec.as_dict(), "configuration": asdict(spec.configurations[0]),
                               "seed": 4, "run_dir": str(run_dir)})["result"]
    assert len(runs[0.0]["curve"]) == 1 and len(runs[0.5]["curve"]) == 4
    assert runs[0.0]["curve"][-1] == runs[0.5]["curve"][-1]  # the same policy at the end
    for key in ("crash_times_s", "durations_s", "mean_duration_s", "crashes"):
        assert runs[0.0][key] == runs[0.5][key], key


def test_an_interrupted_sweep_resumes_without_re_running_finished_runs(one_worker, tmp_path):
    out = tmp_path / "resumed"
    seen = []

    def interrupt_after_two(record):
        seen.append(record)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(open_store(out, TINY), LocalBackend(1), progress=False, on_record=interrupt_after_two)
    store = open_store(out)  # as `qpicar sweep --resume out` opens it
    finished = {(r["configuration"], r["seed"]) for r in store.records()}
    assert finished == {(r["configuration"], r["seed"]) for r in seen}
    stamps = {key: store.record_path(next(c for c in TINY.configurations if c.name == key[0]), key[1]).stat()
              .st_mtime_ns for key in finished}

    outcome = run_sweep(store, LocalBackend(2), progress=False)
    assert set(outcome.skipped) == finished and len(outcome.executed) == 4
    assert not finished & set(outcome.executed)
    for (name, seed), stamp in stamps.items():  # the finished records were not written again
        config = next(c for c in TINY.configurations if c.name == name)
        assert store.record_path(config, seed).stat().st_mtime_ns == stamp
    assert results_of(outcome) == results_of(one_worker[1])
    # Everything was done: another resume runs nothing.
    assert run_sweep(open_store(out), LocalBackend(1), progress=False).executed == []


def test_a_folder_holds_one_sweep(tmp_path):
    open_store(tmp_path / "s", TINY)
    other = SweepSpec(TINY.configurations, (0, 1), curve_every_min=0.5, eval_minutes=0.5)
    with pytest.raises(SweepError, match="holds another sweep"):
        open_store(tmp_path / "s", other)
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="never overwritten"):
        open_store(tmp_path / "user", TINY)


def test_the_grid_from_yaml_multiplies_rows_by_varied_parameters():
    spec = spec_from_yaml("""
seeds: 0-2
curve_every_min: 2
configurations:
  - {row: qtable, minutes: 10, set: {sim: {sonar_noise_std: 0.02}}}
grid:
  rows: [dqn_relu, dqn_softplus]
  set: {agent: {reward_scale: 0.02}}
  vary: {agent.dqn_gamma: [0.3, 0.9]}
""")
    assert spec.seeds == (0, 1, 2) and spec.curve_every_min == 2
    assert [c.name for c in spec.configurations] == [
        "qtable", "dqn_relu_dqn_gamma=0.3", "dqn_relu_dqn_gamma=0.9",
        "dqn_softplus_dqn_gamma=0.3", "dqn_softplus_dqn_gamma=0.9"]
    assert [c.minutes for c in spec.configurations] == [10, 75, 75, 75, 75]
    relu = spec.configurations[2].spec(seed=3)
    assert relu.agent == {"algorithm": "dqn", "dqn_mode": "thesis", "activation": "relu", "reward": "original",
                          "reward_scale": 0.02, "dqn_gamma": 0.9}
    assert relu.seeds == {"sim": 103, "recovery": 104, "agent": 105}  # the experiment's row seeds for seed 3
    assert spec.configurations[0].node_extra() == {"sim": {"sonar_noise_std": 0.02}}
    assert len(spec.runs()) == 15
    for bad, message in (("configurations: [{row: dqn_sigmoid}]", "unknown row"),
                         ("configurations: [{row: qtable, set: {agent: {seed: 3}}}]", "set by the sweep"),
                         ("configurations: [{row: qtable, set: {motor: {x: 1}}}]", "unknown node"),
                         ("seedz: 3", "unknown keys")):
        with pytest.raises(SweepError, match=message):
            spec_from_yaml(bad)
    assert parse_seeds(3) == (0, 1, 2) and parse_seeds("4,9") == (4, 9) and parse_seeds("10") == tuple(range(10))


def test_the_cli_runs_a_sweep_and_writes_results_table_and_figures(tmp_path, capsys):
    out = tmp_path / "cli"
    assert cli.main(["sweep", "--rows", "qtable", "--seeds", "2", "--minutes-q", "1", "--curve-every", "0.5",
                     "--eval-minutes", "0.5", "--vary", "agent.q_gamma=0.1,0.5", "--workers", "2",
                     "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    res = json.loads((out / "results.json").read_text())
    assert [c["name"] for c in res["configurations"]] == ["qtable_q_gamma=0.1", "qtable_q_gamma=0.5"]
    assert all(c["seeds"] == [0, 1] for c in res["configurations"])
    # Everything in the table comes from results.json alone.
    assert summary.markdown(res) in (out / "table.md").read_text() and summary.markdown(res) in printed
    assert (out / "figures" / "learning_curves.png").stat().st_size > 0
    assert (out / "figures" / "mean_duration.png").stat().st_size > 0
    # A finished sweep resumed runs nothing; another sweep into the same folder is refused.
    assert cli.main(["sweep", "--resume", str(out), "--no-progress", "--no-figures"]) == 0
    assert "0 runs now, 4 finished before" in capsys.readouterr().out
    assert cli.main(["sweep", "--rows", "qtable", "--seeds", "3", "--out", str(out)]) == 2
    assert "holds another sweep" in capsys.readouterr().err


def test_progress_shows_done_running_left_and_an_eta():
    stream = io.StringIO()
    q, d = Configuration("qtable", "qtable", 120), Configuration("dqn_relu", "dqn_relu", 75)
    bar = Progress(total=10, skipped=2, slots=2, stream=stream, every_s=0)
    bar.finished(q, 6.0)
    bar.finished(d, 20.0)
    bar.show(4, running={}, left=[q, d, d, q, d, d])
    line = stream.getvalue()
    # 2 Q-tables x 6 s + 4 DQNs x 20 s on 2 slots = 46 s.
    assert "runs 4/10 done (2 finished before), 0 running, 6 left" in line and "ETA 0m46s" in line


def test_a_sweep_through_the_ros_graph_runs_every_node_as_a_process(tmp_path):
    spec = SweepSpec((Configuration("dqn_relu", "dqn_relu", 0.5),), (0,), path="ros", eval_minutes=0.25)
    outcome = run_sweep(open_store(tmp_path / "ros", spec), LocalBackend(1), progress=False)
    assert not outcome.failed
    (record,) = outcome.records
    assert (tmp_path / "ros" / "runs" / "dqn_relu" / "seed0" / "graph.log").is_file()  # the launcher's nodes
    assert record["result"]["crashes"] > 0 and record["timing"]["sim_s"] >= 29.9
    assert [p["minute"] for p in record["result"]["curve"]] == [0.5]  # the agent node saves at the end only


def test_a_row_beats_the_report_only_when_its_whole_interval_is_above():
    from sim_bridge.reports import stats

    def verdict(values, minutes=75.0, row="dqn_relu"):  # the report: DQN ReLU 24.22 s in 75 min
        return summary.beats(stats.estimate(values), minutes, row)["verdict"]

    assert verdict([25.0, 26.0, 27.0, 28.0]) == "yes"
    assert verdict([22.0, 24.0, 26.5, 28.0]) == "no"  # mean above 24.22, interval not
    assert verdict([20.0, 21.0, 22.0]) == "no"
    assert verdict([25.0, 26.0, 27.0], minutes=10.0) == "n/a"  # trained shorter than the report
    assert summary.beats(stats.estimate([27.0, 28.0]), 75.0, "dqn_modern")["against"] == "dqn_softplus"


def test_ctrl_c_stops_a_sweep_at_once_and_resume_runs_only_the_rest(tmp_path, capsys):
    out = tmp_path / "interrupted"
    seeds = 6
    command = [sys.executable, "-m", "qpicar_ros.cli", "sweep", "--rows", "qtable", "--seeds", str(seeds),
               "--minutes-q", "1", "--curve-every", "0.5", "--eval-minutes", "0.5", "--vary", "agent.q_gamma=0.1,0.5",
               "--workers", "2", "--out", str(out), "--no-figures"]
    # A session of its own: SIGINT to its process group is what Ctrl-C in a terminal sends (workers included).
    proc = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while len(list(out.glob("runs/*/seed*.json"))) < 2:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and f"Resume: qpicar sweep --resume {out}" in err
    finished = {p.relative_to(out) for p in out.glob("runs/*/seed*.json")}
    assert 2 <= len(finished) < 2 * seeds
    capsys.readouterr()
    assert cli.main(["sweep", "--resume", str(out), "--no-progress", "--no-figures"]) == 0
    assert f"{2 * seeds - len(finished)} runs now, {len(finished)} finished before" in capsys.readouterr().out
    assert len(json.loads((out / "results.json").read_text())["configurations"][1]["runs"]) == seeds
