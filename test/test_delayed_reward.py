"""A delayed-reward task one step of look-ahead cannot solve: it needs the bootstrap, and none past a terminal.

The corridor (gamma 0.9):

    S --left--> +2, crash (terminal)
    S --forward/right--> C1 --any, -1--> C2 --any, -1--> C3 --any, +10--> goal (terminal)
         (-1)

The only good reward comes three steps after the decisive action at S. The true values are
Q(C3) = 10, Q(C2) = -1 + 9 = 8, Q(C1) = -1 + 7.2 = 6.2, Q(S, forward/right) = -1 + 0.9 * 6.2 = 4.58 and
Q(S, left) = 2, so the right choice at S is to enter the corridor.

- Without the bootstrap (target = r) a learner sees -1 for the corridor and +2 for the crash: it turns left.
- A terminal transition is handed to the learner with a next observation it must ignore, as AgentCore
  hands it a placeholder; here it is C3's, the most valuable state. Bootstrapping past the terminals makes
  Q(C3) = 10 + 0.9 Q(C3) -> 100 and Q(S, left) = 2 + 0.9 * 100 = 92 > Q(S, forward) ~ 70: it turns left.

The learners are built by AgentCore and driven through the calls AgentCore makes (learner.learn with the
raw reward, learner.greedy, DQN q_values), with a uniformly random behaviour policy (Q-learning is off-policy).
"""
import numpy as np
import pytest

from qpicar_ros.core.layout import ACTION_LEFT
from qpicar_ros.learning.agent import AgentConfig, AgentCore

GAMMA = 0.9
TRAP_REWARD, STEP_REWARD, GOAL_REWARD = 2.0, -1.0, 10.0
S, C1, C2, C3 = range(4)
CORRIDOR = (S, C1, C2, C3)
Q_ENTER, Q_TRAP = 4.58, 2.0


def observation(algorithm: str, state: int):
    """A Q-table row, or a one-hot vector for the DQN."""
    if algorithm == "qlearning":
        return 100 + state
    obs = np.zeros(5, np.float32)
    obs[state] = 1.0
    return obs


def train(core: AgentCore, episodes: int, rng: np.random.Generator) -> None:
    algorithm = core.config.algorithm
    obs = {s: observation(algorithm, s) for s in CORRIDOR}
    learner = core.learner
    for _ in range(episodes):
        action = int(rng.integers(3))
        if action == ACTION_LEFT:
            learner.learn(obs[S], action, TRAP_REWARD, obs[C3], True)
            continue
        learner.learn(obs[S], action, STEP_REWARD, obs[C1], False)
        for here, there in ((C1, C2), (C2, C3)):
            learner.learn(obs[here], int(rng.integers(3)), STEP_REWARD, obs[there], False)
        learner.learn(obs[C3], int(rng.integers(3)), GOAL_REWARD, obs[C3], True)


def start_values(core: AgentCore) -> np.ndarray:
    """Q(S, .) in reward units."""
    obs = observation(core.config.algorithm, S)
    if core.config.algorithm == "qlearning":
        return core.learner.q[obs].copy()
    return core.learner.q_values(obs) / core.config.reward_scale


# config, training episodes, tolerance on Q(S, .) (the DQNs approximate)
CASES = {
    "qlearning": (AgentConfig(algorithm="qlearning", q_learning_rate=0.5, q_gamma=GAMMA), 300, 0.05),
    "dqn-thesis": (AgentConfig(algorithm="dqn", dqn_mode="thesis", dqn_gamma=GAMMA, dqn_learning_rate=0.05,
                               reward_scale=0.1, target_sync_steps=25), 700, 0.4),
    "dqn-modern": (AgentConfig(algorithm="dqn", dqn_mode="modern", dqn_gamma=GAMMA, dqn_learning_rate=0.005,
                               reward_scale=0.1, target_sync_steps=50, learning_starts=100, batch_size=32,
                               buffer_size=2000), 300, 0.2),
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("case", list(CASES))
def test_learner_enters_the_corridor_for_the_reward_three_steps_later(case, seed):
    config, episodes, tolerance = CASES[case]
    core = AgentCore(AgentConfig(**{**config.__dict__, "seed": seed}))
    train(core, episodes, np.random.default_rng(100 + seed))
    q = start_values(core)
    assert core.learner.greedy(observation(config.algorithm, S)) != ACTION_LEFT, f"Q(S) = {q}"
    assert q[ACTION_LEFT] == pytest.approx(Q_TRAP, abs=tolerance), f"Q(S) = {q}"
    entering = np.delete(q, ACTION_LEFT)
    assert entering == pytest.approx([Q_ENTER, Q_ENTER], abs=tolerance), f"Q(S) = {q}"
