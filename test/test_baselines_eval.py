"""Baselines evaluated exactly like the learners, the driving metrics in the results, the reward parameter."""
import json
import math

import pytest

from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.reward import REWARDS, original_reward, report_text_reward
from sim_bridge.experiment import baseline_specs, evaluate_policy, report_specs, run_experiment
from sim_bridge.headless import HeadlessRun

BASELINES = {s.name: s for s in baseline_specs()}
METRICS = {"forward_share", "laps", "coverage", "mean_wall_distance", "reward_original", "reward_report_text",
           "reward_task"}


def test_the_reward_parameter_reaches_the_core_and_the_headless_runner(tmp_path):
    assert AgentConfig().reward == "report_text"
    with pytest.raises(ValueError, match="reward"):
        AgentConfig(reward="nope")
    near = (0, 1, 2, 2, 1)  # levels of the five state sensors
    for name in REWARDS:
        run = HeadlessRun({"agent": {"reward": name, "checkpoint": str(tmp_path / f"{name}.npz")},
                           "recovery": {"crash_log": str(tmp_path / f"{name}.csv")}})
        for action in range(3):
            for crash in (False, True):
                assert run.agent.reward(action, near, crash) == REWARDS[name](action, near, crash)
    # task_forward reaches what the learner learns
    run = HeadlessRun({"agent": {"reward": "task", "task_forward": 7.0, "checkpoint": str(tmp_path / "f.npz")},
                       "recovery": {"crash_log": str(tmp_path / "f.csv")}})
    assert run.agent.reward(1, near) == REWARDS["task"](1, near) + 6.5 and run.agent.reward(0, near) == 0.5


def test_the_reward_parameter_reaches_the_gym_env():
    pytest.importorskip("gymnasium")
    from sim_bridge.gym_env import QPiCarEnv

    for name, expected in (("original", original_reward), ("report_text", report_text_reward), (None, None)):
        env = QPiCarEnv(parameters={"agent": {"reward": name}} if name else None)
        env.reset(seed=3)
        for action in (1, 0, 2, 1):
            _, reward, terminated, _, _ = env.step(action)
            want = (expected or report_text_reward)(action, env.state.levels)  # default: report_text
            assert reward == want
            if terminated:
                env.reset()


def test_a_baseline_drives_in_place_of_the_learner_and_learns_nothing():
    core = AgentCore(AgentConfig(policy="full_left"))
    actions = [core.act((2, 2, 2, 2, 2), False, now=0.25 * i) for i in range(5)]
    assert actions == [0] * 5
    core.act((0, 0, 0, 0, 0), True, now=2.0)
    assert core.steps == 0 and core.epsilon == 0.0 and core.episode == 1


def test_baselines_run_through_the_evaluation_path_headless(tmp_path):
    runs = {name: evaluate_policy(spec, tmp_path / name, 2, 1.0, 1000, "headless")
            for name, spec in BASELINES.items()}
    for e in runs.values():
        assert e.baseline and len(e.driving) == 2 and set(e.driving[0]) == METRICS
    # Sensorless full lock never drives straight and circles; random drives forward about a third of the time.
    assert all(d["forward_share"] == 0.0 for d in runs["full_left"].driving)
    # Turning earns nothing under report_text, only its wall penalties: circling never earns more than 0 per step.
    assert all(d["reward_report_text"] <= 0.0 < d["reward_original"] <= 125.0 for d in runs["full_left"].driving)
    assert all(0.2 < d["forward_share"] < 0.5 for d in runs["random"].driving)
    assert sum(runs["random"].crashes) > sum(runs["reactive"].crashes)
    assert all(0.0 < d["coverage"] <= 1.0 and 0.0 < d["mean_wall_distance"] < 0.725 for e in runs.values()
               for d in e.driving)


def test_a_baseline_through_the_ros_graph_in_one_executor_matches_headless(tmp_path):
    spec = BASELINES["reactive"]
    ros = evaluate_policy(spec, tmp_path / "ros", 1, 0.5, 1000, "ros-single")
    headless = evaluate_policy(spec, tmp_path / "headless", 1, 0.5, 1000, "headless")
    assert ros.crashes == headless.crashes and ros.first_crash == pytest.approx(headless.first_crash, abs=1e-3)
    # The monitor's sim/odom poses and cmd_vel actions give the metrics the headless World's poses give.
    (r,), (h,) = ros.driving, headless.driving
    assert r["forward_share"] == pytest.approx(h["forward_share"], abs=0.02) and r["forward_share"] > 0.1
    assert r["mean_wall_distance"] == pytest.approx(h["mean_wall_distance"], abs=0.01)
    assert r["coverage"] == pytest.approx(h["coverage"], rel=0.1)


def test_the_metrics_are_in_results_json_and_table_md(tmp_path):
    out = tmp_path / "results"
    specs = report_specs(0.5, 0.5, seed=3, only=("qtable",))
    run_experiment(specs, out, "test", path="headless", eval_runs=1, eval_minutes=0.5, figures=False)
    record = json.loads((out / "results.json").read_text())
    assert set(record["runs"][0]["driving"]) == METRICS
    assert [e["name"] for e in record["evaluation"]] == ["qtable", "random", "full_left", "reactive"]
    for e in record["evaluation"]:
        assert set(e["driving_mean"]) == METRICS and not math.isnan(e["driving_mean"]["coverage"])
    table = (out / "table.md").read_text()
    assert "| forward share | laps | coverage | wall distance (m) |" in table
    full_left = next(e for e in record["evaluation"] if e["name"] == "full_left")
    assert f"| {full_left['label']} | car | 1 x 0.5 |" in table  # the sim's default profile, named
    assert "| Q-table | car | " in table  # the training run's metrics


def test_every_greedy_evaluation_draws_a_trajectory_and_an_animation_linked_from_the_table(tmp_path):
    from PIL import Image

    out = tmp_path / "results"
    specs = report_specs(0.25, 0.25, seed=3, only=("qtable",))
    run_experiment(specs, out, "test", path="headless", eval_runs=1, eval_minutes=0.1,
                   baselines=[BASELINES["full_left"]])
    record = json.loads((out / "results.json").read_text())
    table = (out / "table.md").read_text()
    for e in record["evaluation"]:
        assert set(e["pictures"]) == {"trajectory", "animation"}
        with Image.open(out / e["pictures"]["trajectory"]) as image:
            assert image.format == "PNG"
        with Image.open(out / e["pictures"]["animation"]) as image:
            assert image.format == "GIF" and image.n_frames > 10
        assert f"[trajectory]({e['pictures']['trajectory']})" in table


def test_profiles_run_every_row_and_baseline_once_per_profile(tmp_path):
    out = tmp_path / "results"
    specs = report_specs(0.25, 0.25, seed=3, only=("qtable",))
    result = run_experiment(specs, out, "test", path="headless", eval_runs=1, eval_minutes=0.25, figures=False,
                            baselines=[BASELINES["full_left"]], profiles=("car", "ideal"))
    assert [(o.profile, o.world_config.profile) for o in result.outcomes] == [("car", "car"), ("ideal", "ideal")]
    assert [(e.name, e.profile) for e in result.evals] == [("qtable", "car"), ("full_left", "car"),
                                                           ("qtable", "ideal"), ("full_left", "ideal")]
    record = json.loads((out / "results.json").read_text())
    assert [r["crash_log"] for r in record["runs"]] == ["car/qtable/crash_log.csv", "ideal/qtable/crash_log.csv"]
    table = (out / "table.md").read_text()
    assert "## Training, `car` profile" in table and "## Training, `ideal` profile" in table
    assert "| Q-table | ideal |" in table and "SB3 peer row: skipped" in table
