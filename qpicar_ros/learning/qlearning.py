"""Tabular Q-learning over the 243 states x 3 actions (report).

Update: Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a')), with no bootstrap
term after a terminal (crash) transition.
"""
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from qpicar_ros.core.discretise import N_STATES
from qpicar_ros.core.layout import ACTION_NAMES

N_ACTIONS = len(ACTION_NAMES)


@dataclass(frozen=True)
class QLearningConfig:
    learning_rate: float = 0.01  # alpha
    gamma: float = 0.1


class QTableLearner:
    explores = False  # epsilon-greedy: AgentCore explores for it

    def __init__(self, config: QLearningConfig, rng: np.random.Generator):
        self.config = config
        self.rng = rng  # breaks ties between equal Q-values, so a zero table does not always turn left
        self.q = np.zeros((N_STATES, N_ACTIONS))

    def greedy(self, state: int) -> int:
        row = self.q[state]
        best = np.flatnonzero(row == row.max())
        return int(best[0] if len(best) == 1 else self.rng.choice(best))

    def learn(self, state: int, action: int, reward: float, next_state: int, terminal: bool) -> float:
        """Apply the report's update; return the squared TD error (the "loss" of the progress topic)."""
        alpha, gamma = self.config.learning_rate, self.config.gamma
        target = reward if terminal else reward + gamma * self.q[next_state].max()
        td_error = target - self.q[state, action]
        self.q[state, action] = (1.0 - alpha) * self.q[state, action] + alpha * target
        return float(td_error**2)

    def state(self) -> tuple[dict, dict]:
        """(payload, metadata) of a checkpoint: the learned table."""
        return {"q": self.q}, {}

    def restore(self, payload: Mapping, meta: Mapping) -> None:
        """Take a checkpoint's learned table (ValueError, KeyError: it does not fit)."""
        q = payload["q"]
        if q.shape != self.q.shape:
            raise ValueError(f"Q-table shape {q.shape}, expected {self.q.shape}")
        self.q[:] = q
