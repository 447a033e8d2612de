"""The DQN's configuration, without torch: the agent's parameters, a Q-table or cem agent and `qpicar evaluate` of
a baseline import this, and only a DQN pays torch's import (seconds; issue 23). The learner: qpicar_ros.learning.dqn.
"""
from dataclasses import dataclass

MODES = ("thesis", "modern")
ACTIVATIONS = ("relu", "tanh", "softplus")  # dqn.LAYERS: the torch.nn class of each
N_INPUTS = 5


@dataclass(frozen=True)
class DQNConfig:
    mode: str = "thesis"
    activation: str = "relu"
    hidden: tuple[int, ...] = (15,)
    learning_rate: float = 0.01
    gamma: float = 0.3
    target_sync_steps: int = 100  # copy policy -> target every this many learning steps
    reward_scale: float = 0.01  # rewards are multiplied by this before learning (see msg_notes/agent.md)
    # modern mode only
    buffer_size: int = 10_000
    batch_size: int = 32
    train_frequency: int = 1  # one mini-batch step every this many transitions (1: every one)
    learning_starts: int = 200  # transitions collected before the first mini-batch
    max_grad_norm: float = 10.0
    n_step: int = 1
    n_inputs: int = N_INPUTS

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"dqn mode must be one of {MODES}, got {self.mode!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {ACTIVATIONS}, got {self.activation!r}")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ValueError(f"hidden must list at least one positive layer width, got {self.hidden}")
        if self.n_step < 1 or (self.n_step > 1 and self.mode != "modern"):
            raise ValueError(f"n_step must be 1, or more in modern mode (replay), got {self.n_step}")
        if self.train_frequency < 1 or (self.train_frequency > 1 and self.mode != "modern"):
            raise ValueError(f"train_frequency must be 1, or more in modern mode (replay), got {self.train_frequency}")
