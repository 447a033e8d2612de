"""A saved DQN's greedy policy from numpy copies of its weights, for an agent that does not learn (learn=false):
the torch network's actions (DQNLearner.greedy), without importing torch (seconds per process; issue 23).

    learner = GreedyQNetwork(config.dqn_config())
    learner.restore(payload, meta)       # a checkpoint's payload (checkpoint.load(..., tensors=False))
    action = learner.greedy(obs)

Why they are torch's actions: numpy adds a layer's products in another order than torch does, so most of its
Q-values differ from torch's in the last bits. But any float32 sum of n products and a bias, in any order, lies
within gamma_(n+1) (|W| |x| + |b|) of the exact sum (Higham, Accuracy and Stability of Numerical Algorithms,
3.1; gamma_k = k u / (1 - k u), u = 2^-24), and ReLU moves no value further from the exact one. So the forward
pass carries a bound E on |Q - exact Q| that holds for numpy's Q-values and torch's alike (twice gamma, for the
float64 rounding of E itself and flushed denormals). Where numpy's best Q-value beats every other by more than
2 (E_best + E_other), torch's argmax is the same action; otherwise (a near tie, rare) the action is the torch
network's own, built on first need. A tanh or softplus network (not bounded here) always acts through torch.
"""
from collections.abc import Mapping

import numpy as np

from qpicar_ros.learning.dqn_config import DQNConfig
from qpicar_ros.learning.qlearning import N_ACTIONS

UNIT_ROUNDOFF = 2.0**-24  # float32
FLUSHED = 2.0**-125  # more than any one float32 operation loses when it flushes a denormal to zero


class GreedyQNetwork:
    explores = False  # as DQNLearner: learn=false, so nobody explores

    def __init__(self, config: DQNConfig):
        self.config = config
        self.bounded = config.activation == "relu"
        self.layers: list[tuple] = []  # per linear layer: weight, bias (float32); |weight|, bias's error, gamma
        self.policy: dict[str, np.ndarray] = {}  # the policy network's state dict
        self.torch_network = None
        self.torch_actions = 0  # actions torch chose (near ties, or an unbounded activation)
        self.learn_steps = 0

    def restore(self, payload: Mapping, meta: Mapping) -> None:
        """Take a checkpoint's policy network; KeyError or RuntimeError where DQNLearner.restore raises them for a
        missing field or a network of another shape (its target network and optimiser state are not used)."""
        payload["target"], payload["optimizer"]  # noqa: B018 - a checkpoint without them is refused, as by torch
        widths = (self.config.n_inputs, *self.config.hidden, N_ACTIONS)
        names = [f"network.{2 * i}.{p}" for i in range(len(widths) - 1) for p in ("weight", "bias")]
        policy = payload["policy"]
        if sorted(policy) != sorted(names):
            raise RuntimeError(f"state dict keys {sorted(policy)}, the network has {names}")
        # float32, as load_state_dict copies a saved tensor into the network's float32 parameters
        self.policy = {name: np.asarray(policy[name]).astype(np.float32) for name in names}
        self.layers = []
        for i, (n_in, n_out) in enumerate(zip(widths, widths[1:], strict=False)):
            weight, bias = self.policy[names[2 * i]], self.policy[names[2 * i + 1]]
            if weight.shape != (n_out, n_in) or bias.shape != (n_out,):
                raise RuntimeError(f"layer {i}: weight {weight.shape}, bias {bias.shape}; the network has "
                                   f"({n_out}, {n_in}), ({n_out},)")
            k = n_in + 1  # terms of each sum: the products and the bias
            gamma = 2.0 * k * UNIT_ROUNDOFF / (1.0 - k * UNIT_ROUNDOFF)
            bias_error = gamma * np.abs(bias.astype(np.float64)) + k * FLUSHED
            self.layers.append((weight, bias, np.abs(weight.astype(np.float64)), bias_error, gamma))
        self.learn_steps = int(meta.get("learn_steps", 0))

    def q_values_and_bound(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Q-values as numpy computes them in float32, E): torch's Q-values and the exact ones are within E."""
        h, error = obs, np.zeros(obs.shape, dtype=np.float64)
        last = len(self.layers) - 1
        for i, (weight, bias, weight_abs, bias_error, gamma) in enumerate(self.layers):
            z = weight @ h + bias
            # either pass's input is within `error` of the exact one, so |its input| <= |h| + 2 error
            error = weight_abs @ ((1.0 + 2.0 * gamma) * error + gamma * np.abs(h)) + bias_error
            h = z if i == last else np.maximum(z, np.float32(0.0))
        return h, error

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return self.q_values_and_bound(obs)[0]

    def greedy(self, obs: np.ndarray) -> int:
        if self.bounded:
            q, error = (v.tolist() for v in self.q_values_and_bound(obs))  # Python floats: exact, and quicker here
            best = max(range(len(q)), key=q.__getitem__)  # the first of equals, as np.argmax
            # NaN (an overflow) fails the test too
            if all(q[best] - q[j] > 2.0 * (error[best] + error[j]) for j in range(len(q)) if j != best):
                return best
        self.torch_actions += 1
        return self._torch_greedy(obs)

    def _torch_greedy(self, obs: np.ndarray) -> int:
        from qpicar_ros.learning import dqn  # torch: only now

        if self.torch_network is None:
            self.torch_network = dqn.network_of(self.config, self.policy)
        return int(np.argmax(dqn.q_values(self.torch_network, obs)))

    def learn(self, *transition) -> float | None:
        raise RuntimeError("a greedy DQN (learn=false) does not learn")

    def state(self) -> tuple[dict, dict]:
        raise RuntimeError("a greedy DQN (learn=false) has no optimiser state to save")
