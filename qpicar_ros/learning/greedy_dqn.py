"""A saved DQN's greedy policy from numpy copies of its weights, for an agent that does not learn (learn=false):
the torch network's actions (DQNLearner.greedy), without importing torch (seconds per process; issue 23).

    learner = GreedyQNetwork(config.dqn_config())
    learner.restore(payload, meta)       # a checkpoint's payload (checkpoint.load(..., tensors=False))
    action = learner.greedy(obs)

Why they are torch's actions: numpy adds a layer's products in another order than torch does, so most of its
Q-values differ from torch's in the last bits. But any float32 sum of n products and a bias, in any order, lies
within gamma_(n+1) (|W| |x| + |b|) of the exact sum (Higham, Accuracy and Stability of Numerical Algorithms,
3.1; gamma_k = k u / (1 - k u), u = 2^-24; torch's float32 matmul at its default, "highest" precision), and
ReLU moves no value further from the exact one. So the forward pass carries a bound E on |Q - exact Q| that
holds for numpy's Q-values and torch's alike (twice gamma, for the float64 rounding of E itself; flushed
denormals). Where numpy's best Q-value beats every other by more than 2 (E_best + E_other), torch's argmax is
the same action. Else a finer bound (proved_action: the difference of two Q-values, each rounding's way to it)
decides most of the rest (the committed car nets leave 0 to 6 in 10^4 decisions); a true near tie (Q-values
1e-6 apart do occur) is the torch network's own call, that network built on first need. A tanh or softplus network (not
bounded here) always acts through torch.
"""
from collections.abc import Mapping
from typing import Any

import numpy as np

from qpicar_ros.learning.dqn_config import DQNConfig
from qpicar_ros.learning.qlearning import N_ACTIONS

UNIT_ROUNDOFF, UNIT_ROUNDOFF64 = 2.0**-24, 2.0**-53  # float32, float64
FLUSHED = 2.0**-125  # more than any one float32 operation loses when it flushes a denormal to zero
SLACK = 1.01  # on bounds computed in float64, whose own rounding is some 1e-14 of them


def gamma(terms: int, unit_roundoff: float) -> float:
    """Higham's gamma_k: the relative error bound of a sum of k terms (products each rounded once), any order."""
    return terms * unit_roundoff / (1.0 - terms * unit_roundoff)


class Layer:
    """One linear layer: its float32 weights as the network holds them, and what the bounds need of them."""

    def __init__(self, weight: np.ndarray, bias: np.ndarray):
        self.weight, self.bias = weight, bias
        terms = weight.shape[1] + 1  # of each sum: the products and the bias
        self.weight64, self.bias64 = weight.astype(np.float64), bias.astype(np.float64)
        self.gamma, self.gamma64 = gamma(terms, UNIT_ROUNDOFF), gamma(terms, UNIT_ROUNDOFF64)
        self.flushed = terms * FLUSHED
        self.weight_abs, self.bias_abs = np.abs(self.weight64), np.abs(self.bias64)
        self.weight_plus, self.weight_minus = np.maximum(self.weight64, 0.0), np.maximum(-self.weight64, 0.0)


class GreedyQNetwork:
    explores = False  # as DQNLearner: learn=false, so nobody explores

    def __init__(self, config: DQNConfig):
        self.config = config
        self.bounded = config.activation == "relu"
        self.layers: list[Layer] = []
        self.policy: dict[str, np.ndarray] = {}  # the policy network's state dict
        self.torch_network: Any = None  # a dqn.QNetwork once a near tie needs it (torch: imported then)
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
            self.layers.append(Layer(weight, bias))
        self.learn_steps = int(meta.get("learn_steps", 0))

    def float32_pass(self, obs: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """numpy's float32 pass: per layer its sums z (before the ReLU) and E, within which torch's z and the exact
        z lie (twice gamma: slack for the float64 rounding of E and of the tests on it)."""
        h, error, out = obs, np.zeros(obs.shape, dtype=np.float64), []
        for i, layer in enumerate(self.layers):
            z = layer.weight @ h + layer.bias
            g = 2.0 * layer.gamma
            # either pass's input is within `error` of the exact one, so |its input| <= |h| + 2 error
            error = layer.weight_abs @ ((1.0 + 2.0 * g) * error + g * np.abs(h)) + g * layer.bias_abs + layer.flushed
            out.append((z, error))
            h = np.maximum(z, np.float32(0.0)) if i < len(self.layers) - 1 else z
        return out

    def q_values_and_bound(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Q-values as numpy computes them in float32, E): torch's Q-values and the exact ones are within E."""
        return self.float32_pass(obs)[-1]

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        return self.q_values_and_bound(obs)[0]

    def greedy(self, obs: np.ndarray) -> int:
        if self.bounded:
            passes = self.float32_pass(obs)
            q, error = (v.tolist() for v in passes[-1])  # Python floats: exact, and quicker here
            best = max(range(len(q)), key=q.__getitem__)  # the first of equals, as np.argmax
            # NaN (an overflow) fails the test too
            if all(q[best] - q[j] > 2.0 * (error[best] + error[j]) for j in range(len(q)) if j != best):
                return best
            proved = self.proved_action(obs, passes)
            if proved is not None:
                return proved
        self.torch_actions += 1
        return self._torch_greedy(obs)

    def proved_action(self, obs: np.ndarray, passes: list) -> int | None:
        """Torch's action where a finer bound proves it, else None (a near tie). The finer bound follows how each
        sum's rounding reaches the difference of two Q-values (a float64 pass standing for the exact one): through
        the ReLUs whose side no rounding can change, with its sign, the other ReLUs taking their E."""
        exact, rounding = self._float64_pass(obs), self._torch_rounding(obs, passes)
        q, q_error = exact[-1]
        best = int(np.argmax(q))
        hidden = list(zip(exact, passes, rounding, self.layers, strict=True))[-2::-1]  # last hidden layer first
        for j in (j for j in range(len(q)) if j != best):
            weights = self.layers[-1].weight64
            c = weights[best] - weights[j]  # d(Q_best - Q_j) / d(the last hidden layer's outputs)
            bound = rounding[-1][best] + rounding[-1][j] + q_error[best] + q_error[j]
            for (z, e), (_, box), r, layer in hidden:
                active, inactive = z - e - box >= 0.0, z + e + box <= 0.0  # exact and torch's sums alike
                unstable = ~(active | inactive)
                bound += np.abs(c[unstable]) @ box[unstable]
                c = np.where(active, c, 0.0)
                bound += np.abs(c) @ r
                c = c @ layer.weight64
            if not q[best] - q[j] > SLACK * bound:
                return None
        return best

    def _float64_pass(self, obs: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per layer the sums in float64 and a bound on their distance to the exact sums."""
        h, error, out = obs.astype(np.float64), np.zeros(obs.shape, dtype=np.float64), []
        for i, layer in enumerate(self.layers):
            z = layer.weight64 @ h + layer.bias64
            error = (layer.weight_abs @ error + layer.gamma64 * (layer.weight_abs @ np.abs(h) + layer.bias_abs)
                     + layer.flushed)
            out.append((z, error))
            h = np.maximum(z, 0.0) if i < len(self.layers) - 1 else z
        return out

    def _torch_rounding(self, obs: np.ndarray, passes: list) -> list[np.ndarray]:
        """Per layer a bound on the rounding of torch's own sums, in any order: each partial sum is a sum of some
        of the terms, so at most max(P, N) (the sums of the positive and of the negative terms), and the n
        additions lose gamma_n of that; the products u |W| |x|. Torch's input x is within 2 E of numpy's (E of
        the layer before, float32_pass); a hidden layer's x >= 0 (a ReLU's)."""
        x, error, out = obs.astype(np.float64), np.zeros(obs.shape, dtype=np.float64), []
        for i, layer in enumerate(self.layers):
            above, below = np.maximum(x, 0.0) + 2.0 * error, np.maximum(-x, 0.0)  # bounds on x's parts
            positive = layer.weight_plus @ above + layer.weight_minus @ below + np.maximum(layer.bias64, 0.0)
            negative = layer.weight_plus @ below + layer.weight_minus @ above + np.maximum(-layer.bias64, 0.0)
            adding = gamma(layer.weight.shape[1], UNIT_ROUNDOFF) * (1.0 + UNIT_ROUNDOFF)
            out.append(adding * np.maximum(positive, negative)
                       + UNIT_ROUNDOFF * (layer.weight_abs @ (above + below)) + layer.flushed)
            z, error = passes[i]
            x = np.maximum(z, np.float32(0.0)).astype(np.float64)
        return out

    def _torch_greedy(self, obs: np.ndarray) -> int:
        from qpicar_ros.learning import dqn  # torch: only now

        if self.torch_network is None:
            self.torch_network = dqn.network_of(self.config, self.policy)
        return int(np.argmax(dqn.q_values(self.torch_network, obs)))

    def learn(self, *transition) -> float | None:
        raise RuntimeError("a greedy DQN (learn=false) does not learn")

    def state(self) -> tuple[dict, dict]:
        raise RuntimeError("a greedy DQN (learn=false) has no optimiser state to save")
