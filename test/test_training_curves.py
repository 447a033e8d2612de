"""Training curves for TensorBoard: the agent node's tensorboard_dir, the headless run and `qpicar experiment`.

Event files are read back with tensorboard's own reader (skipped where tensorboard is not installed, as in
test_scalar_log.py); with the parameter off, or tensorboard missing, nothing is imported or written.
"""
import builtins
import math

import pytest
from test_agent_node import CRASH, OPEN, Harness, make_agent

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.learning.reward import REWARDS
from sim_bridge.experiment import report_specs, run_experiment, train
from sim_bridge.experiment.run import curves_dir

TAGS = {"crash_free_time", "mean_crash_free_time", "epsilon", "loss", "reward"}


def read_scalars(logdir) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(logdir))
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


class ImportWatch:
    """Every import of tensorboard (or torch's writer of it) from now on, in `seen`; missing() makes them fail."""

    def __init__(self, monkeypatch):
        self.seen, self.fail, real_import = [], False, builtins.__import__

        def watched(name, *args, **kwargs):
            if name.startswith(("torch.utils.tensorboard", "tensorboard")):
                self.seen.append(name)
                if self.fail:
                    raise ImportError(f"No module named {name!r}")
            return real_import(name, *args, **kwargs)

        monkeypatch.setattr(builtins, "__import__", watched)

    def missing(self) -> None:
        self.fail = True


@pytest.fixture
def tensorboard_imports(monkeypatch):
    return ImportWatch(monkeypatch)


def drive_two_episodes(h: Harness) -> list[tuple[int, list, float]]:
    """Two episodes (3 and 4 transitions): [(episode, each transition's (action, next levels), its duration)]."""
    actions = {CarModel().action_twist(a): a for a in range(3)}
    episodes, stamp = [], 0.0
    for episode, driven in ((1, 3), (2, 4)):
        transitions = []
        for k in range(driven):
            h.send(OPEN, stamp=stamp)
            transitions.append((actions[(h.cmds[-1].linear.x, h.cmds[-1].angular.z)],
                                CRASH if k == driven - 1 else OPEN))
            stamp += 0.25
        h.crash_and_recover(stamp=stamp)
        episodes.append((episode, transitions, h.agent.core.last_duration))  # by the node's clock
        stamp += 1.0
    return episodes


def test_the_agent_node_writes_each_episodes_scalars(ros_context, executor, spin_until, tmp_path):
    pytest.importorskip("tensorboard")
    logdir = tmp_path / "runs" / "q_seed0"
    agent = make_agent(ros_context, tmp_path, tensorboard_dir=str(logdir))
    episodes = drive_two_episodes(Harness(ros_context, executor, spin_until, agent))
    executor.remove_node(agent)
    agent.destroy_node()  # closes the writer: everything on disk
    scalars = read_scalars(logdir)
    assert set(scalars) == TAGS
    steps = [3, 7]  # transitions learned at each episode's end: the x of every curve
    assert [(s, round(v, 4)) for s, v in scalars["epsilon"]] == [(3, 0.695), (7, 0.69)]
    assert [s for s, _ in scalars["loss"]] == steps
    for (episode, _, duration), (step, logged) in zip(episodes, scalars["crash_free_time"], strict=True):
        assert step == steps[episode - 1] and logged == pytest.approx(duration)
    report_text = REWARDS["report_text"]  # the agent's default reward: each episode's mean per-step reward
    expected = [sum(report_text(a, levels) for a, levels in t) / len(t) for _, t, _ in episodes]
    assert [s for s, _ in scalars["reward"]] == steps
    assert [v for _, v in scalars["reward"]] == pytest.approx(expected)
    assert scalars["mean_crash_free_time"][1][1] == pytest.approx((episodes[0][2] + episodes[1][2]) / 2)


def test_off_by_default_nothing_is_imported_or_written(ros_context, executor, spin_until, tmp_path,
                                                       tensorboard_imports):
    agent = make_agent(ros_context, tmp_path)
    drive_two_episodes(Harness(ros_context, executor, spin_until, agent))
    executor.remove_node(agent)
    agent.destroy_node()
    assert not agent.curves.logger.enabled and not agent.curves.logger.missing
    assert tensorboard_imports.seen == []
    assert all(p.name.startswith("agent.npz") for p in tmp_path.rglob("*"))  # the checkpoint (and its lock) only


def test_asked_for_without_tensorboard_the_agent_says_so_and_drives_on(ros_context, executor, spin_until, tmp_path,
                                                                       tensorboard_imports):
    tensorboard_imports.missing()
    agent = make_agent(ros_context, tmp_path, tensorboard_dir=str(tmp_path / "runs"))
    assert agent.curves.logger.missing and tensorboard_imports.seen  # it tried, and logs nothing
    h = Harness(ros_context, executor, spin_until, agent)
    drive_two_episodes(h)
    assert agent.core.episode == 2 and h.cmds
    executor.remove_node(agent)
    agent.destroy_node()
    assert not (tmp_path / "runs").exists()


def test_a_headless_training_run_writes_the_same_curves(tmp_path):
    pytest.importorskip("tensorboard")
    (spec,) = report_specs(0.5, 0.5, seed=4, only=("qtable",))
    logdir = tmp_path / "curves"
    outcome = train(spec, tmp_path / "run", "headless", extra_overrides={"agent": {"tensorboard_dir": str(logdir)}})
    scalars = read_scalars(logdir)
    assert set(scalars) == TAGS and len(scalars["crash_free_time"]) == outcome.summary.crashes > 0
    xs = [s for s, _ in scalars["epsilon"]]
    assert xs == sorted(xs) and xs[0] > 0
    assert all(math.isfinite(v) for _, v in scalars["reward"])


def test_the_experiment_writes_one_run_folder_per_row_and_seed(tmp_path, capsys):
    pytest.importorskip("tensorboard")
    specs = report_specs(0.25, 0.25, seed=7, only=("qtable", "dqn_modern"))
    board = tmp_path / "board"
    run_experiment(specs, tmp_path / "results", "test", path="headless", eval_runs=0, figures=False,
                   tensorboard=board)
    assert sorted(p.name for p in board.iterdir()) == ["dqn_modern_seed307", "qtable_seed7"]
    for spec in specs:
        assert {"epsilon", "crash_free_time"} <= set(read_scalars(curves_dir(board, spec, None)))
    with pytest.raises(FileExistsError, match="TensorBoard run folder"):  # never mixed with another run's events
        run_experiment(specs, tmp_path / "again", "test", path="headless", eval_runs=0, tensorboard=board)


def test_the_experiment_command_without_tensorboard_says_so_and_runs(tmp_path, capsys, monkeypatch):
    from qpicar_ros.cli import main as cli
    from qpicar_ros.learning import scalar_log

    monkeypatch.setattr(scalar_log, "tensorboard_installed", lambda: False)
    assert cli.main(["experiment", "--headless", "--rows", "qtable", "--minutes-q", "0.1", "--eval-runs", "0",
                     "--no-figures", "--no-progress", "--out", str(tmp_path / "r"),
                     "--tensorboard", str(tmp_path / "board")]) == 0
    assert "tensorboard is not installed" in capsys.readouterr().err
    assert not (tmp_path / "board").exists()
