"""Deep Q-network (PyTorch): 5 inputs -> hidden layer(s) -> 3 Q-values, in two modes.

`thesis` reproduces the report: every transition is learned online as it happens (a batch
of one), the loss is the squared difference between the policy network's Q(s,a) and the
target network's r + gamma max Q'(s'), the optimiser is plain gradient descent (SGD; the
report says "backpropagation and gradient descent"), and the target network is a clone of
the policy network re-synced every `target_sync_steps` transitions. No replay memory.

`modern` adds the stabilisers the report names as future work: a replay buffer sampled in
mini-batches (one every `train_frequency` transitions), the Double DQN target (the policy network
picks a', the target network rates it), Huber loss, Adam and gradient-norm clipping. Read top to
bottom like CleanRL's dqn.py.
With n_step > 1 (modern only) the buffer holds n-step transitions: the discounted sum of the next n
rewards and the state n steps on, bootstrapped with gamma^n (fewer steps where an episode ended first).
"""
from collections import deque
from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from qpicar_ros.learning import optim
from qpicar_ros.learning.dqn_config import ACTIVATIONS, MODES, N_INPUTS, DQNConfig  # noqa: F401 - importable from here
from qpicar_ros.learning.qlearning import N_ACTIONS

LAYERS = {"relu": nn.ReLU, "tanh": nn.Tanh, "softplus": nn.Softplus}  # an activation name -> its layer


class QNetwork(nn.Module):
    def __init__(self, hidden: tuple[int, ...], activation: str, n_inputs: int = N_INPUTS):
        super().__init__()
        layers, width = [], n_inputs
        for h in hidden:
            layers += [nn.Linear(width, h), LAYERS[activation]()]
            width = h
        layers.append(nn.Linear(width, N_ACTIONS))
        self.network = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Each layer's forward, not its __call__: the same ops without nn.Module's hook handling around every
        # layer, which took as long as the layers' own arithmetic in a DQN step.
        for layer in self.network:
            x = layer.forward(x)
        return x


def q_values(network: QNetwork, obs: np.ndarray) -> np.ndarray:
    """The network's Q-values of one observation: what the agent acts on (DQNLearner.greedy, GreedyQNetwork)."""
    with torch.no_grad():
        return network(torch.from_numpy(obs).unsqueeze(0))[0].numpy()


def network_of(config: DQNConfig, policy: Mapping[str, np.ndarray]) -> QNetwork:
    """A policy network holding these weights (a state dict's arrays), on one thread as AgentCore runs a DQN."""
    torch.set_num_threads(1)
    network = QNetwork(config.hidden, config.activation, config.n_inputs)
    network.load_state_dict({name: torch.from_numpy(values) for name, values in policy.items()})
    return network


class ReplayBuffer:
    """A ring buffer of transitions in numpy arrays, sampled uniformly with the agent's own Generator."""

    def __init__(self, size: int, n_inputs: int = N_INPUTS):
        self.obs = np.zeros((size, n_inputs), dtype=np.float32)
        self.next_obs = np.zeros((size, n_inputs), dtype=np.float32)
        self.actions = np.zeros(size, dtype=np.int64)
        self.rewards = np.zeros(size, dtype=np.float32)
        self.terminals = np.zeros(size, dtype=np.float32)
        self.discounts = np.zeros(size, dtype=np.float32)  # gamma^k of the bootstrap, k the steps it spans
        self.size, self.count, self.pos = size, 0, 0

    def add(self, obs, action, reward, next_obs, terminal, discount: float = 1.0) -> None:
        i = self.pos
        self.obs[i], self.actions[i], self.rewards[i] = obs, action, reward
        self.next_obs[i], self.terminals[i], self.discounts[i] = next_obs, float(terminal), discount
        self.pos = (i + 1) % self.size
        self.count = min(self.count + 1, self.size)

    def sample(self, batch_size: int, rng: np.random.Generator):
        idx = rng.integers(0, self.count, size=batch_size)
        return (self.obs[idx], self.actions[idx], self.rewards[idx], self.next_obs[idx], self.terminals[idx],
                self.discounts[idx])


class NStep:
    """Turns 1-step transitions into n-step ones: (s_t, a_t, r_t + g r_t+1 + ... + g^(k-1) r_t+k-1, s_t+k, done,
    g^k) with k = n, or fewer where the episode ended (a terminal) before n steps."""

    def __init__(self, n: int, gamma: float):
        self.n, self.gamma = n, gamma
        self.window: deque = deque()

    def push(self, obs, action, reward, next_obs, terminal) -> list[tuple]:
        """The n-step transitions completed by this step (none, one, or all that are left at a terminal)."""
        self.window.append((obs, action, reward))
        out = []
        if len(self.window) == self.n:
            out.append(self._first(next_obs, terminal))
        if terminal:
            while self.window:
                out.append(self._first(next_obs, True))
        return out

    def _first(self, next_obs, terminal: bool) -> tuple:
        ret = sum(self.gamma**k * r for k, (_, _, r) in enumerate(self.window))
        obs, action, _ = self.window[0]
        k = len(self.window)
        self.window.popleft()
        return obs, action, ret, next_obs, terminal, self.gamma**k


class DQNLearner:
    explores = False  # epsilon-greedy: AgentCore explores for it

    def __init__(self, config: DQNConfig, seed: int, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        torch.manual_seed(seed)  # network initialisation is the only use of torch's global RNG
        self.q_network = QNetwork(config.hidden, config.activation, config.n_inputs)
        self.target_network = QNetwork(config.hidden, config.activation, config.n_inputs)
        self.target_network.load_state_dict(self.q_network.state_dict())
        if config.mode == "thesis":
            self.optimizer = optim.SGD(self.q_network.parameters(), lr=config.learning_rate)
            self.buffer = None
        else:
            self.optimizer = optim.Adam(self.q_network.parameters(), lr=config.learning_rate)
            self.buffer = ReplayBuffer(config.buffer_size, config.n_inputs)
        self.n_step = NStep(config.n_step, config.gamma) if config.n_step > 1 else None
        self.learn_steps = 0
        self.transitions = 0  # learn() calls: every train_frequency-th takes a mini-batch step

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return q_values(self.q_network, obs)

    def greedy(self, obs: np.ndarray) -> int:
        return int(np.argmax(self.q_values(obs)))

    def learn(self, obs, action: int, reward: float, next_obs, terminal: bool) -> float | None:
        """Learn from one transition; return the loss, or None when no gradient step was taken."""
        cfg = self.config
        reward *= cfg.reward_scale
        if self.buffer is None:
            batch = (obs[None], np.array([action]), np.array([reward], dtype=np.float32), next_obs[None],
                     np.array([float(terminal)], dtype=np.float32), np.array([cfg.gamma], dtype=np.float32))
        else:
            if self.n_step is None:
                self.buffer.add(obs, action, reward, next_obs, terminal, cfg.gamma)
            else:
                for transition in self.n_step.push(obs, action, reward, next_obs, terminal):
                    self.buffer.add(*transition)
            self.transitions += 1
            if self.buffer.count < max(cfg.learning_starts, cfg.batch_size) or self.transitions % cfg.train_frequency:
                return None
            batch = self.buffer.sample(cfg.batch_size, self.rng)
        obs_b, actions_b, rewards_b, next_obs_b, terminals_b, discounts_b = (torch.from_numpy(np.asarray(x))
                                                                             for x in batch)

        # The TD target: no bootstrap past a terminal (crash) transition.
        with torch.no_grad():
            if self.buffer is None:
                next_q = self.target_network(next_obs_b).max(dim=1).values
            else:  # Double DQN: the policy network chooses a', the target network values it
                next_actions = self.q_network(next_obs_b).argmax(dim=1, keepdim=True)
                next_q = self.target_network(next_obs_b).gather(1, next_actions).squeeze(1)
            td_target = rewards_b + discounts_b * next_q * (1.0 - terminals_b)
        q_taken = self.q_network(obs_b).gather(1, actions_b.unsqueeze(1)).squeeze(1)
        if self.buffer is None:
            loss = nn.functional.mse_loss(q_taken, td_target)
        else:
            loss = nn.functional.smooth_l1_loss(q_taken, td_target)

        self.optimizer.zero_grad()
        loss.backward()
        if self.buffer is not None:
            optim.clip_grad_norm(self.q_network.parameters(), cfg.max_grad_norm)
        self.optimizer.step()

        self.learn_steps += 1
        if self.learn_steps % cfg.target_sync_steps == 0:
            self.target_network.load_state_dict(self.q_network.state_dict())
        return float(loss.item())

    def state(self) -> tuple[dict, dict]:
        """(payload, metadata) of a checkpoint: both networks, the optimiser and the step count."""
        payload = {"policy": self.q_network.state_dict(), "target": self.target_network.state_dict(),
                   "optimizer": self.optimizer.state_dict()}
        return payload, {"learn_steps": self.learn_steps}

    def restore(self, payload: Mapping, meta: Mapping) -> None:
        """Take a checkpoint's networks and optimiser (KeyError, RuntimeError: they do not fit); the configured
        learning rate applies, so a run can continue with a changed one."""
        self.q_network.load_state_dict(payload["policy"])
        self.target_network.load_state_dict(payload["target"])
        self.optimizer.load_state_dict(payload["optimizer"])
        for group in self.optimizer.param_groups:
            group["lr"] = self.config.learning_rate
        self.learn_steps = int(meta.get("learn_steps", 0))
        self.transitions = int(meta.get("steps", 0))  # AgentCore's count of learned transitions: the same count
