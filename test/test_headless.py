"""The headless runner: the graph's core classes in one loop, no ROS."""
import pytest
from gym_replay import gym_replay, headless_decisions

from qpicar_ros.core.crashlog import read_crash_log
from qpicar_ros.core.discretise import Thresholds
from qpicar_ros.core.params import build
from qpicar_ros.core.recovery import RecoveryConfig
from sim_bridge.headless import HeadlessRun, graph_parameters
from sim_bridge.world import WorldConfig


def overrides(tmp_path, algorithm="qlearning", seed=0, learn=True, checkpoint=None):
    suffix = ".npz" if algorithm == "qlearning" else ".pt"
    return {
        "sim": {"seed": seed},
        "recovery": {"seed": seed + 1, "crash_log": str(tmp_path / "crash_log.csv")},
        "agent": {"algorithm": algorithm, "seed": seed + 2, "learn": learn,
                  "checkpoint": str(checkpoint or tmp_path / f"checkpoint{suffix}")},
    }


def test_parameters_come_from_the_nodes_config_files(tmp_path):
    params = graph_parameters(overrides(tmp_path))
    assert set(params) == {"sim", "discretiser", "recovery", "agent"}
    assert params["recovery"]["reverse_steps"] == 3  # config/recovery.yaml
    assert params["recovery"]["crash_log"].endswith("crash_log.csv")  # the override wins
    assert build(Thresholds, params["discretiser"]).crash == pytest.approx(0.12)
    assert build(RecoveryConfig, {**params["recovery"], "pause_before": 0.3}).pause_before == pytest.approx(0.3)
    assert build(WorldConfig, {"arena_diameter": 2.0, "forward_speed": 0.3}).car.forward_speed == pytest.approx(0.3)


def test_a_run_writes_one_crash_log_row_per_crash_and_stops_at_the_clock(tmp_path):
    run = HeadlessRun(overrides(tmp_path))
    run.run_until(60.0)
    run.close()
    assert run.sim_time == pytest.approx(60.0)
    rows = read_crash_log(tmp_path / "crash_log.csv")
    assert len(rows) == run.crashes > 3  # a beginner crashes every few seconds in the 1.45 m arena
    assert [r.episode for r in rows] == list(range(1, len(rows) + 1))
    assert all(0.0 <= r.start_time < r.end_time <= 60.0 for r in rows)
    # Episodes never overlap: the next starts after the previous crash's recovery (>= 2 s of pauses).
    assert all(b.start_time >= a.end_time + 2.0 - 1e-6 for a, b in zip(rows, rows[1:], strict=False))
    assert run.agent.episode == run.crashes  # the agent saw every crash as a terminal step
    assert (tmp_path / "checkpoint.npz").is_file()


def test_the_same_seeds_give_the_same_run_and_other_seeds_another(tmp_path):
    def crash_times(folder, seed):
        folder.mkdir()
        run = HeadlessRun(overrides(folder, "dqn", seed=seed))
        run.run_until(30.0)
        return [r.end_time for r in read_crash_log(folder / "crash_log.csv")]

    first = crash_times(tmp_path / "a", 0)
    assert first and crash_times(tmp_path / "b", 0) == first
    assert crash_times(tmp_path / "c", 7) != first


def test_greedy_evaluation_leaves_the_policy_file_untouched(tmp_path):
    train = HeadlessRun(overrides(tmp_path / "train"))
    train.run_until(20.0)
    train.close()
    policy = tmp_path / "train" / "checkpoint.npz"
    before = policy.read_bytes()
    evaluation = HeadlessRun(overrides(tmp_path / "eval", learn=False, checkpoint=policy))
    evaluation.run_until(20.0)
    evaluation.close()
    assert evaluation.agent.epsilon == 0.0
    assert policy.read_bytes() == before


def test_a_restarted_run_continues_the_crash_log_numbering(tmp_path):
    first = HeadlessRun(overrides(tmp_path))
    first.run_until(20.0)
    first.close()
    n = len(read_crash_log(tmp_path / "crash_log.csv"))
    second = HeadlessRun(overrides(tmp_path))
    second.run_until(20.0)
    rows = read_crash_log(tmp_path / "crash_log.csv")
    assert [r.episode for r in rows] == list(range(1, len(rows) + 1)) and len(rows) > n


def test_dropped_readings_are_handled_as_the_nodes_handle_them(tmp_path):
    """NaN readings (REP 117 invalid) keep the last valid value; a sensor without one for 0.5 s stops the car."""
    settings = overrides(tmp_path)
    settings["sim"]["sonar_dropout"] = 0.3
    run = HeadlessRun(settings)
    run.run_until(60.0)
    assert run.state_input.health["front"].invalid > 0
    assert run.stale_ticks > 0  # three NaNs in a row on one of six sensors happens within a minute
    assert run.crashes == len(read_crash_log(tmp_path / "crash_log.csv")) > 0


@pytest.mark.parametrize("algorithm", ["qlearning", "dqn"])
def test_the_gym_env_given_the_same_seeds_and_actions_drives_the_same_run(tmp_path, algorithm):
    """The env senses and recovers through the same tick path: every state, pose and crash is the same."""
    pytest.importorskip("gymnasium")
    settings = overrides(tmp_path, algorithm, seed=4)
    decisions = headless_decisions(settings, 90.0)
    replayed = gym_replay(settings, decisions, tmp_path / "gym_crash_log.csv")
    assert len(decisions) > 100 and replayed == decisions
    crashes = read_crash_log(tmp_path / "crash_log.csv")
    assert len(crashes) > 5 and read_crash_log(tmp_path / "gym_crash_log.csv") == crashes
