"""Learns-something tests in the spirit of Stable-Baselines3's identity tests.

The tiny problem ("lane"): the car drives between two walls at lateral cell x in 0..6;
x = 0 or 6 touches a wall (a crash). Turning moves it one cell left or right; driving
forward drifts it one cell either way at random. The levels of the five sensors follow
from the distances to the walls, and the reward is the project's reward(). A policy that
turns away from a near wall never crashes; a random policy crashes after about eight steps.
"""
from dataclasses import replace

import numpy as np
import pytest

from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT
from qpicar_ros.learning.agent import AgentConfig, AgentCore

WIDTH = 6
MAX_STEPS = 200


def lane_levels(x: int) -> tuple[int, ...]:
    def lv(d):  # cells to the wall -> level: touching -1, one cell 0, two cells 1, farther 2
        return min(d - 1, 2)

    left, right = lv(x), lv(WIDTH - x)
    return (left, 2, right, left, right)  # left_diag, front, right_diag, left, right


def run_episode(core: AgentCore, rng: np.random.Generator, t0: float) -> tuple[int, float]:
    """One episode: steps until the crash (or MAX_STEPS, truncated)."""
    x, now = 3, t0
    for step in range(MAX_STEPS):
        crash = x in (0, WIDTH)
        action = core.act(lane_levels(x), crash, now=now)
        if action is None:
            return step, now
        if action == ACTION_LEFT:
            x -= 1
        elif action == ACTION_RIGHT:
            x += 1
        else:
            assert action == ACTION_FORWARD
            x += rng.choice((-1, 1))
        now += 0.1
    core.truncate()
    return MAX_STEPS, now


def train_and_evaluate(config: AgentConfig, train_steps: int) -> float:
    """Mean greedy episode length after `train_steps` of training (training skipped when 0: random policy)."""
    rng = np.random.default_rng(1)
    core, now = AgentCore(config), 0.0
    steps = 0
    while steps < train_steps:
        n, now = run_episode(core, rng, now)
        steps += n
    evaluator = AgentCore(replace(config, learn=False))  # greedy, no updates, same learned values
    evaluator.learner = core.learner
    lengths = [run_episode(evaluator, rng, 0.0)[0] for _ in range(20)]
    return float(np.mean(lengths))


def random_policy_length() -> float:
    # epsilon 1 forever: the uniformly random policy
    config = AgentConfig(epsilon_start=1.0, epsilon_decay=0.0, epsilon_min=1.0)
    rng = np.random.default_rng(1)
    core = AgentCore(config)
    return float(np.mean([run_episode(core, rng, 0.0)[0] for _ in range(200)]))


THRESHOLD = 150  # mean greedy episode length, of MAX_STEPS = 200; the random policy drives about 8


def test_random_policy_stays_below_threshold():
    assert random_policy_length() < 30


@pytest.mark.parametrize(
    "config",
    [
        AgentConfig(algorithm="qlearning"),
        AgentConfig(algorithm="dqn", dqn_mode="thesis", activation="relu"),
        AgentConfig(algorithm="dqn", dqn_mode="thesis", activation="softplus"),
        AgentConfig(algorithm="dqn", dqn_mode="modern"),
    ],
    ids=["qlearning", "dqn-thesis-relu", "dqn-thesis-softplus", "dqn-modern"],
)
def test_learner_beats_threshold_random_policy_does_not(config):
    # The report's defaults everywhere (the DQN with its reward_scale 0.01: with 1.0, SGD diverges here).
    assert train_and_evaluate(config, train_steps=1500) >= THRESHOLD


def test_a_crash_on_the_first_state_after_a_recovery_is_an_episode_and_repeated_crash_states_are_not():
    core = AgentCore(AgentConfig(algorithm="qlearning", seed=0))
    clear, crashed = [2, 2, 2, 2, 2], [0, 2, 2, 2, 2]
    assert core.act(clear, crash=False, now=0.0) is not None
    core.act(crashed, crash=True, now=1.0)  # a crash after a decision: the usual terminal step
    core.set_recovering(True)
    core.act(crashed, crash=True, now=1.25)  # still the same crash (the car is at the wall)
    assert core.episode == 1
    core.set_recovering(False)
    core.act(crashed, crash=True, now=3.0)  # the recovery ended at the wall: crashed before any decision
    assert core.episode == 2 and core.last_duration == 0.0
    core.act(crashed, crash=True, now=3.25)  # the same crash again, before the next recovery
    assert core.episode == 2
    before = core.epsilon
    core.set_recovering(True)
    core.set_recovering(False)
    assert core.act(clear, crash=False, now=6.0) is not None and core.epsilon == before
