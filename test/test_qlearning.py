"""Tabular Q-learning: the report's update by hand, terminal handling, and the AgentCore episode logic."""
import math

import numpy as np
import pytest

from qpicar_ros.core.discretise import state_index
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.qlearning import QLearningConfig, QTableLearner
from qpicar_ros.learning.reward import reward

OPEN = (2, 2, 2, 2, 2)
NEAR = (1, 1, 1, 1, 1)
CRASH = (2, -1, 2, 2, 2)


def test_update_matches_hand_computed_values():
    learner = QTableLearner(QLearningConfig(learning_rate=0.01, gamma=0.1), np.random.default_rng(0))
    s, s2 = 10, 20
    learner.q[s, 1] = 4.0
    learner.q[s2] = [1.0, 7.0, -3.0]
    learner.learn(s, 1, 125.0, s2, terminal=False)
    # (1 - 0.01) * 4 + 0.01 * (125 + 0.1 * 7) = 3.96 + 1.257
    assert learner.q[s, 1] == pytest.approx(5.217)
    assert learner.q[s2].tolist() == [1.0, 7.0, -3.0]  # only Q(s, a) moves


def test_terminal_update_does_not_bootstrap():
    learner = QTableLearner(QLearningConfig(learning_rate=0.5, gamma=0.9), np.random.default_rng(0))
    learner.q[7] = [100.0, 100.0, 100.0]
    learner.learn(3, 2, -60.0, 7, terminal=True)
    assert learner.q[3, 2] == pytest.approx(0.5 * -60.0)


def test_greedy_breaks_ties_at_random_but_follows_the_max():
    learner = QTableLearner(QLearningConfig(), np.random.default_rng(0))
    assert {learner.greedy(0) for _ in range(50)} == {0, 1, 2}
    learner.q[0, 2] = 0.1
    assert {learner.greedy(0) for _ in range(20)} == {2}


def greedy_core(**kwargs) -> AgentCore:
    # epsilon 0 so every action is the greedy one
    return AgentCore(AgentConfig(epsilon_start=0.0, epsilon_min=0.0, q_learning_rate=0.5, **kwargs))


def test_core_learns_each_transition_and_the_crash_as_terminal():
    core = greedy_core(reward="original")  # reward(next_levels) below is the original code's
    q = core.learner.q
    a0 = core.act(OPEN, False, now=0.0)
    assert a0 is not None and q.sum() == 0  # nothing learned before an outcome is seen
    a1 = core.act(NEAR, False, now=0.1)
    core.learn_pending()
    assert q[state_index(OPEN), a0] == pytest.approx(0.5 * reward(NEAR))  # next state's max was 0
    q[state_index(CRASH)] = 1000.0  # a bootstrap from the crash state would show
    assert core.act(CRASH, True, now=0.5) is None
    assert q[state_index(NEAR), a1] == pytest.approx(0.5 * reward(CRASH))
    assert core.episode == 1
    assert core.stats().duration == pytest.approx(0.5)
    assert core.steps == 2


def test_core_episode_protocol_silent_while_recovering_new_episode_after():
    core = greedy_core()
    core.act(OPEN, False, now=0.0)
    core.set_recovering(True)  # recovery/active may arrive before the crash state
    assert core.act(CRASH, True, now=1.0) is None
    assert core.episode == 1
    assert core.act(OPEN, False, now=1.1) is None  # dropped while recovering
    assert core.dropped_states == 1
    core.set_recovering(False)
    steps = core.steps
    assert core.act(NEAR, False, now=3.0) is not None  # first state of the new episode: no transition
    assert core.steps == steps
    core.act(CRASH, True, now=5.0)
    assert core.episode == 2
    assert core.stats().duration == pytest.approx(2.0)
    assert core.stats().mean_duration == pytest.approx(1.5)


def test_repeated_crash_states_end_one_episode():
    core = greedy_core()
    core.act(OPEN, False, now=0.0)
    for t in (1.0, 1.1, 1.2):
        assert core.act(CRASH, True, now=t) is None
    assert core.episode == 1


def test_truncation_drops_the_unfinished_action_and_does_not_count():
    core = greedy_core()
    core.act(OPEN, False, now=0.0)
    core.act(NEAR, False, now=0.1)
    core.truncate()
    assert core.steps == 1  # the first transition was seen whole and learned (bootstrapped)
    assert core.episode == 0 and core.truncated_episodes == 1
    assert math.isnan(core.stats().duration)


def test_recovery_ending_without_a_crash_state_truncates():
    core = greedy_core()
    core.act(OPEN, False, now=0.0)
    core.set_recovering(True)
    core.set_recovering(False)
    assert core.truncated_episodes == 1 and core.episode == 0


def test_epsilon_decays_per_episode_and_is_zero_when_not_learning():
    core = AgentCore(AgentConfig())
    assert core.epsilon == 0.7
    for i in range(3):
        core.act(OPEN, False, now=i)
        core.act(CRASH, True, now=i + 0.5)
    assert core.epsilon == pytest.approx(0.7 - 3 * 0.005)
    assert AgentCore(AgentConfig(learn=False)).epsilon == 0.0


def test_not_learning_leaves_the_table_untouched():
    core = AgentCore(AgentConfig(learn=False))
    for i in range(20):
        core.act(OPEN if i % 2 else NEAR, i % 5 == 4, now=i)
    assert core.learner.q.sum() == 0 and core.steps == 0


def test_same_seed_same_actions():
    def actions(seed):
        core = AgentCore(AgentConfig(seed=seed))
        return [core.act(OPEN if i % 3 else NEAR, False, now=i) for i in range(200)]

    assert actions(3) == actions(3)
    assert actions(3) != actions(4)


def test_qlearning_refuses_ranges_input():
    with pytest.raises(ValueError, match="ranges"):
        AgentConfig(algorithm="qlearning", input="ranges")
