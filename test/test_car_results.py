"""The car learner's committed evidence: the README and the card show docs/results/best, the committed policy
loads and drives, and the car graph (fake devices) starts with a cem policy and drives it."""
import os
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import qpicar_launch
from geometry_msgs.msg import Twist
from rclpy.node import Node

from qpicar_ros.learning.agent import AgentConfig, AgentCore
from sim_bridge import car_results, evaluation

ROOT = Path(__file__).resolve().parent.parent
BEST = ROOT / "docs" / "results" / "best"
CEM = ["agent.algorithm:=cem", "agent.input:=car", "agent.reward:=task", "agent.learn:=false"]


def test_the_readme_and_the_card_show_the_committed_evaluations():
    readme, card = car_results.render(ROOT / "README.md", BEST)
    assert readme == (ROOT / "README.md").read_text(), "python -m sim_bridge.car_results README.md docs/results/best"
    assert card == (BEST / car_results.CARD).read_text()


def test_the_committed_policy_is_a_cem_checkpoint_that_drives_the_same_as_evaluated():
    agent = evaluation.policy_overrides(str(BEST / "policy.npz"))
    assert agent["algorithm"] == "cem" and agent["input"] == "car"
    committed = car_results.load(BEST)["best_car"]["runs"][0]
    again = evaluation.drive(agent, committed["seed"], committed["duration_s"])  # 10 simulated min: under 1 s
    assert again["forward_share"] > 0.0  # it drives straight ahead some of the time, unlike the full-lock circle
    assert again["crashes"] == committed["crashes"]


def test_the_car_graph_starts_with_a_cem_policy_and_drives_it(tmp_path, executor, spin_until):
    core = AgentCore(AgentConfig(algorithm="cem", input="car", reward="task", learn=False))
    core.learner.search.mean = np.random.default_rng(0).standard_normal(core.learner.policy.n_params)
    policy = tmp_path / "policy.npz"
    core.save(policy)
    env = dict(os.environ, QPICAR_DATA_DIR=str(tmp_path))
    with qpicar_launch(["car", "hardware.use_fake_devices:=true", *CEM, f"agent.checkpoint:={policy}"], env) as (
            proc, lines):
        probe = Node("probe", context=executor.context)
        executor.add_node(probe)
        commands = []
        probe.create_subscription(Twist, "cmd_vel", commands.append, 10)
        assert spin_until(lambda: sum(c.linear.x > 0.0 for c in commands) >= 3, timeout=30.0), "".join(lines)
        assert any("cem, learn=False" in line for line in lines), "".join(lines)
    assert proc.returncode == 0, "".join(lines)


@pytest.mark.parametrize("name", ["reactive_car", "full_left_car", "best_car"])
def test_every_committed_evaluation_has_a_run_per_seed(name):
    result = car_results.load(BEST)[name]
    assert [r["seed"] for r in result["runs"]] == list(range(100, 110))
    assert result["summary"]["seeds"] == 10 and result["minutes"] == 10.0
