"""Policy search: a linear policy over the car observation, its weights searched by the cross-entropy method.

    policy = make_policy(n_inputs, hidden=0)          # 0: LinearPolicy; H > 0: MLPPolicy, H tanh units
    action = policy.act(weights, observation)         # argmax of W @ [observation, 1] (+ the hidden layer's)
    search = CrossEntropySearch(CEMConfig(), policy.n_params, rng)
    candidates = search.ask()                          # population x n_params
    search.tell(fitness)                               # one number per candidate, higher is better

CEM keeps a diagonal Gaussian over the weights: sample a population, keep the elite fraction with the best
fitness, refit mean and standard deviation to the elite, and add `noise` to the variance so the search does not
collapse before it has found a good region (Szita and Lorincz 2006, "noisy CEM"). It needs no gradient, no value
function and no discount: a candidate is judged by what it did over its whole evaluation (msg_notes/car_learner.md,
"Policy search"), by `fitness`: the task itself, time between crashes at a forward share of at least MIN_FORWARD.

Two users: the offline trainer (sim_bridge/policy_training.py) evaluates whole populations in parallel simulator
runs; PolicySearchLearner, the agent's learner for algorithm=cem, runs the same search online on the car, one
candidate after another, each judged by its own stretch of driving (`candidate_steps`).
"""
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from qpicar_ros.core.layout import ACTION_FORWARD
from qpicar_ros.learning.qlearning import N_ACTIONS


@dataclass(frozen=True)
class CEMConfig:
    population: int = 16
    elite: int = 4
    initial_std: float = 1.0
    noise: float = 0.01  # added to the elite's variance each generation
    candidate_steps: int = 240  # online: a candidate drives until a crash or this many control steps (60 s)
    hidden: int = 0  # the policy's hidden tanh units (make_policy; 0: linear)

    def __post_init__(self):
        if not 1 <= self.elite <= self.population:
            raise ValueError(f"elite must be in 1..population ({self.population}), got {self.elite}")
        if self.hidden < 0:
            raise ValueError(f"hidden units must be >= 0, got {self.hidden}")


def _affine(weights: np.ndarray, rows: int, x: np.ndarray) -> np.ndarray:
    """W @ [x, 1], W the `rows` x (len(x) + 1) matrix whose rows are `weights` in order."""
    w = weights.reshape(rows, x.size + 1)
    return w[:, :-1] @ x + w[:, -1]


class LinearPolicy:
    """Scores = W @ [observation, 1] (W: N_ACTIONS x (n_inputs + 1), flattened row by row); the action is the
    best score, the lowest index on a tie."""

    hidden = 0

    def __init__(self, n_inputs: int):
        self.n_inputs = n_inputs
        self.n_params = N_ACTIONS * (n_inputs + 1)

    def scores(self, weights: np.ndarray, observation: np.ndarray) -> np.ndarray:
        return _affine(weights, N_ACTIONS, observation)

    def act(self, weights: np.ndarray, observation: np.ndarray) -> int:
        return int(np.argmax(self.scores(weights, observation)))


class MLPPolicy(LinearPolicy):
    """LinearPolicy's scores plus one hidden layer's: W @ [x, 1] + V @ tanh(U @ [x, 1]), x the observation,
    U: hidden x (n_inputs + 1), V: N_ACTIONS x hidden. The weights are W's (LinearPolicy's layout), then U's, then
    V's, each row by row; with V = 0 it drives as the linear policy of W, so the search's zero mean starts where
    the linear one does, and the hidden units add what one affine score cannot: a score that turns on only where
    two readings meet (a near front and open diagonals), as walls and pillars do in a room."""

    def __init__(self, n_inputs: int, hidden: int):
        if hidden < 1:
            raise ValueError(f"an MLPPolicy needs at least one hidden unit, got {hidden} (0: LinearPolicy)")
        super().__init__(n_inputs)
        self.hidden = hidden
        self._linear = self.n_params
        self._in = hidden * (n_inputs + 1)
        self.n_params = self._linear + self._in + N_ACTIONS * hidden

    def scores(self, weights: np.ndarray, observation: np.ndarray) -> np.ndarray:
        units = np.tanh(_affine(weights[self._linear:self._linear + self._in], self.hidden, observation))
        v = weights[self._linear + self._in:].reshape(N_ACTIONS, self.hidden)
        return super().scores(weights[:self._linear], observation) + v @ units


def make_policy(n_inputs: int, hidden: int = 0) -> LinearPolicy:
    """The cem policy with `hidden` tanh units (0: the linear policy, as the committed one)."""
    return MLPPolicy(n_inputs, hidden) if hidden else LinearPolicy(n_inputs)


MIN_FORWARD = 0.25  # the forward share a policy must reach (the reactive controller drives about 0.15)
FORWARD_PENALTY = 5.0  # per unit of forward share short of MIN_FORWARD, in log seconds per crash


def survival(seconds: float, crashes: int) -> float:
    """log(seconds / (crashes + 1)): fitness without its forward floor (a crash-free drive counts one crash)."""
    return math.log(seconds / (crashes + 1))


def fitness(seconds: float, crashes: int, forward_share: float, min_forward: float = MIN_FORWARD,
            forward_penalty: float = FORWARD_PENALTY) -> float:
    """log(seconds / (crashes + 1)) - forward_penalty * max(0, min_forward - forward_share).

    The time between crashes, on a log scale so that doubling it is worth the same from 30 s as from 300 s (a
    crash-free evaluation counts as one crash at its end), at a forward share of at least MIN_FORWARD: each 0.01
    short of it costs as much as a 5 % shorter time between crashes. Without that floor the full-lock circle
    (a crash every ~34 s, never forward) is the search's trap: every candidate that drives forward early on
    crashes sooner, and a per-step reward that charges crashes linearly makes the circle win every generation.
    """
    return survival(seconds, crashes) - forward_penalty * max(0.0, min_forward - forward_share)


class CrossEntropySearch:
    def __init__(self, config: CEMConfig, n_params: int, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.mean = np.zeros(n_params)
        self.std = np.full(n_params, config.initial_std)
        self.generation = 0

    def ask(self) -> np.ndarray:
        """A population of candidates (rows), drawn around the mean."""
        noise = self.rng.standard_normal((self.config.population, self.mean.size))
        return self.mean + self.std * noise

    def tell(self, candidates: np.ndarray, scores) -> None:
        """Refit the distribution to the elite of `candidates` by their `scores` (fitness: higher is better)."""
        scores = np.asarray(scores, dtype=float)
        if scores.shape != (len(candidates),) or not np.all(np.isfinite(scores)):
            raise ValueError(f"expected {len(candidates)} finite fitness values, got {scores}")
        elite = candidates[np.argsort(-scores, kind="stable")[:self.config.elite]]
        self.mean = elite.mean(axis=0)
        self.std = np.sqrt(elite.var(axis=0) + self.config.noise)
        self.generation += 1

    def state(self) -> dict:
        return {"mean": self.mean, "std": self.std}

    def restore(self, payload: Mapping, generation: int) -> None:
        for name in ("mean", "std"):
            if payload[name].shape != self.mean.shape:
                raise ValueError(f"policy {name} shape {payload[name].shape}, expected {self.mean.shape}")
        self.mean, self.std = np.array(payload["mean"], dtype=float), np.array(payload["std"], dtype=float)
        self.generation = generation


class PolicySearchLearner:
    """The agent's learner for algorithm=cem. Greedy (learn=false): the search's mean. Learning: each candidate of
    the current population drives in turn until its first crash or `candidate_steps` control steps, and its fitness
    is `fitness` of that stretch, in control steps; after the last, the search refits (tell) and draws the next
    population."""

    explores = True  # the candidates are the exploration: no epsilon on top

    def __init__(self, config: CEMConfig, n_inputs: int, rng: np.random.Generator, learning: bool):
        self.config = config
        self.policy = make_policy(n_inputs, config.hidden)
        self.search = CrossEntropySearch(config, self.policy.n_params, rng)
        self.learning = learning
        self._population = None
        self._fitness: list[float] = []
        self._steps = self._crashes = self._forward = 0

    @property
    def weights(self) -> np.ndarray:
        """The weights that drive now: the current candidate while learning, else the mean."""
        if not self.learning:
            return self.search.mean
        if self._population is None:
            self._population = self.search.ask()
        return self._population[len(self._fitness)]

    def greedy(self, observation: np.ndarray) -> int:
        return self.policy.act(self.weights, observation)

    def learn(self, obs, action: int, reward: float, next_obs, terminal: bool) -> None:
        """Count the transition for the candidate that drove it; its evaluation ends on a crash or its time."""
        self._steps += 1
        self._crashes += bool(terminal)
        self._forward += action == ACTION_FORWARD
        if terminal or self._steps >= self.config.candidate_steps:
            self._fitness.append(fitness(self._steps, self._crashes, self._forward / self._steps))
            self._steps = self._crashes = self._forward = 0
            if len(self._fitness) == self.config.population:
                self.search.tell(self._population, self._fitness)
                self._population, self._fitness = None, []
        return None

    def state(self) -> tuple[dict, dict]:
        """(payload, metadata) of a checkpoint: the search's distribution (an unfinished population is dropped)."""
        return self.search.state(), {"generation": self.search.generation}

    def restore(self, payload: Mapping, meta: Mapping) -> None:
        self.search.restore(payload, int(meta.get("generation", 0)))
