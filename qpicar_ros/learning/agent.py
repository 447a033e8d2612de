"""AgentCore: the one place where the per-tick agent logic lives (no ROS).

The agent node and the headless runner both drive it, one call per learning state:

    core = AgentCore(AgentConfig(algorithm="dqn"))
    action = core.act(levels, crash, ranges, now)   # None on a crash state or while recovering
    ...publish the action...
    core.learn_pending()                            # learn after the command is out (act also flushes first)
    core.set_recovering(True / False)               # from recovery/active

Episodes: an episode starts at the first non-crash state after recovery and ends at the next
crash state, whose transition is learned as terminal (no bootstrap). A transition whose next
state was seen is always learned with bootstrapping; when an episode is cut short without a
crash (time limit, `truncate`), only the action whose outcome was never seen is dropped, and
the episode counts neither as a crash nor for the epsilon schedule.
"""
import math
import uuid
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from qpicar_ros import params
from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.baselines import BASELINES
from qpicar_ros.learning.dqn import ACTIVATIONS, MODES, DQNConfig, DQNLearner
from qpicar_ros.learning.observation import INPUTS, STATE_ENCODING_VERSION, level_vector, range_vector, table_index
from qpicar_ros.learning.qlearning import N_ACTIONS, QLearningConfig, QTableLearner
from qpicar_ros.learning.reward import DEFAULT_REWARD, REWARDS
from qpicar_ros.learning.schedule import EpsilonSchedule

ALGORITHMS = ("qlearning", "dqn")
LEARNER = "learner"
POLICIES = (LEARNER, *BASELINES)  # what picks the actions: the algorithm's learner, or a fixed baseline
KIND_OF = {"qlearning": "qtable", "dqn": "dqn"}
# A DQN checkpoint only fits a network of the same shape and optimiser.
DQN_ARCHITECTURE = ("dqn_mode", "activation", "hidden", "input")


@dataclass(frozen=True)
class AgentConfig:
    """Every agent hyperparameter, each an agent node parameter (qpicar_ros/params.py) of the field's name.

    The learners' defaults are read from their own configs (QLearningConfig, DQNConfig): one place each.
    """

    algorithm: str = params.field("qlearning", "qlearning (the report's 243 x 3 Q-table) or dqn", choices=ALGORITHMS)
    policy: str = params.field(LEARNER, "what drives: learner (the algorithm's policy) or a fixed baseline of "
                               "qpicar_ros.learning.baselines (random, full_left, reactive; never learns)",
                               choices=POLICIES)
    reward: str = params.field(DEFAULT_REWARD, "report_text (forward earns the most, turns the same, a wall "
                               "penalty) or original (the original code's state-only reward)", choices=tuple(REWARDS))
    learn: bool = params.field(True, "true: learn (epsilon-greedy); false: greedy evaluation of the loaded policy, "
                               "no updates")
    seed: int = params.field(0, "seed of exploration, tie-breaking, network initialisation and replay sampling",
                             low=0, high=2**31 - 1)
    epsilon_start: float = params.field(0.7, "epsilon of the first episode", low=0.0, high=1.0)
    epsilon_decay: float = params.field(0.005, "subtracted from epsilon after every episode", low=0.0, high=1.0)
    epsilon_min: float = params.field(0.005, "floor of epsilon", low=0.0, high=1.0)
    stats_window: int = params.field(10, "episodes in the progress mean", low=1, high=100_000)
    q_learning_rate: float = params.field(QLearningConfig.learning_rate, "Q-learning alpha", low=0.0, high=1.0)
    q_gamma: float = params.field(QLearningConfig.gamma, "Q-learning discount", low=0.0, high=1.0)
    dqn_mode: str = params.field(DQNConfig.mode, "thesis (online SGD, no replay, as the report) or modern (replay, "
                                 "Double DQN, Huber, Adam)", choices=MODES)
    activation: str = params.field(DQNConfig.activation, "hidden-layer activation of the DQN", choices=ACTIVATIONS)
    input: str = params.field("levels", "DQN input: levels (the five levels, as the report) or ranges (five ranges "
                              "/ 2.55 m)", choices=INPUTS)
    hidden: tuple[int, ...] = params.field(DQNConfig.hidden, "widths of the DQN's hidden layers", array=int)
    dqn_learning_rate: float = params.field(DQNConfig.learning_rate, "DQN optimiser learning rate", low=0.0,
                                            high=1.0)
    dqn_gamma: float = params.field(DQNConfig.gamma, "DQN discount", low=0.0, high=1.0)
    target_sync_steps: int = params.field(DQNConfig.target_sync_steps, "copy the policy network to the target "
                                          "network every this many learning steps", low=1, high=10_000_000)
    reward_scale: float = params.field(DQNConfig.reward_scale, "rewards are multiplied by this before the DQN "
                                       "learns them", low=1e-6, high=1e3)
    buffer_size: int = params.field(DQNConfig.buffer_size, "modern: replay buffer capacity (transitions)", low=1,
                                    high=10_000_000)
    batch_size: int = params.field(DQNConfig.batch_size, "modern: mini-batch size", low=1, high=65_536)
    learning_starts: int = params.field(DQNConfig.learning_starts, "modern: transitions collected before the first "
                                        "mini-batch", low=0, high=10_000_000)
    max_grad_norm: float = params.field(DQNConfig.max_grad_norm, "modern: gradient-norm clipping", low=1e-6,
                                        high=1e6)

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        for name, allowed in (("algorithm", ALGORITHMS), ("dqn_mode", MODES), ("activation", tuple(ACTIVATIONS)),
                              ("input", INPUTS), ("policy", POLICIES), ("reward", tuple(REWARDS))):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if self.algorithm == "qlearning" and self.input != "levels":
            raise ValueError("the Q-table indexes levels; input=ranges needs algorithm=dqn")
        self.schedule()
        self.dqn_config()

    def schedule(self) -> EpsilonSchedule:
        return EpsilonSchedule(self.epsilon_start, self.epsilon_decay, self.epsilon_min)

    def qlearning_config(self) -> QLearningConfig:
        return QLearningConfig(learning_rate=self.q_learning_rate, gamma=self.q_gamma)

    def dqn_config(self) -> DQNConfig:
        return DQNConfig(
            mode=self.dqn_mode, activation=self.activation, hidden=self.hidden,
            learning_rate=self.dqn_learning_rate, gamma=self.dqn_gamma, target_sync_steps=self.target_sync_steps,
            reward_scale=self.reward_scale, buffer_size=self.buffer_size, batch_size=self.batch_size,
            learning_starts=self.learning_starts, max_grad_norm=self.max_grad_norm,
        )

    @classmethod
    def from_mapping(cls, values: Mapping) -> "AgentConfig":
        """An AgentConfig from any mapping of parameters (params.build); unknown keys are ignored."""
        return params.build(cls, values)


@dataclass(frozen=True)
class EpisodeStats:
    episode: int  # finished (crashed) episodes so far
    epsilon: float  # for the next episode
    duration: float  # crash-free duration of the last episode, s
    mean_duration: float  # mean over the last stats_window episodes, s
    loss: float  # mean loss of the last episode's learning steps (NaN for none)
    steps: int  # transitions learned so far


class AgentCore:
    def __init__(self, config: AgentConfig, run_id: str | None = None):
        self.config = config
        self.run_id = run_id or uuid.uuid4().hex
        self.rng = np.random.default_rng(config.seed)
        if config.algorithm == "dqn":
            import torch

            torch.set_num_threads(1)  # a 5-15-3 net is fastest single-threaded; the car has few cores
            self.learner = DQNLearner(config.dqn_config(), config.seed, self.rng)
        else:
            self.learner = QTableLearner(config.qlearning_config(), self.rng)
        # A baseline drives instead of the learner (its own Generator from the agent's seed) and learns nothing.
        self.baseline = BASELINES[config.policy](config.seed) if config.policy != LEARNER else None
        self.learning = config.learn and self.baseline is None
        self.reward = REWARDS[config.reward]  # what the learner learns (scored with the others in _score)
        # Every reward of every completed transition, learning or not: what a greedy run's behaviour earns per step
        # under each reward (msg_notes/agent.md compares spinning, a wall lap and the learned policies with it).
        self.reward_sums = dict.fromkeys(REWARDS, 0.0)
        self.scored_steps = 0
        self.schedule = config.schedule()
        self.episode = 0
        self.steps = 0
        self.recovering = False
        self.dropped_states = 0  # states that arrived while recovering
        self.truncated_episodes = 0
        self._pending = None  # (obs, action) of the last command, awaiting its next state
        self._queue = []  # transitions waiting for learn_pending()
        self._episode_start = None
        self._no_state_yet = True  # the episode has seen no state: a crash now still ends it (see act)
        self._episode_losses = []
        self._durations = deque(maxlen=config.stats_window)
        self.last_duration = math.nan
        self.last_loss = math.nan

    @property
    def epsilon(self) -> float:
        return self.schedule.value(self.episode) if self.learning else 0.0

    def observe(self, levels: Sequence[int], ranges: Mapping[str, float] | None = None):
        if self.config.algorithm == "qlearning":
            return table_index(levels)
        if self.config.input == "ranges":
            if ranges is None:
                raise ValueError("input=ranges needs the five ranges with every state")
            return range_vector(ranges)
        return level_vector(levels)

    def act(self, levels: Sequence[int], crash: bool, ranges: Mapping[str, float] | None = None,
            now: float = 0.0) -> int | None:
        """The action for this state, or None (crash state: learn the terminal step; recovering: drop)."""
        self.learn_pending()
        if crash:
            if self._pending is not None:
                self._enqueue(self._score(levels), None, terminal=True)
                self.learn_pending()  # before the episode closes, so its loss counts for it
                self._end_episode(now)
            elif self._no_state_yet:
                # Crashed on the episode's first state (the recovery left the car at a wall): an episode without a
                # decision, counted as the crash log and the original code count it (epsilon decays per crash).
                self._episode_start = now
                self._end_episode(now)
            return None
        if self.recovering:
            self.dropped_states += 1
            return None
        obs = self.observe(levels, ranges)
        self._no_state_yet = False
        if self._pending is None:
            self._episode_start = now
        else:
            self._enqueue(self._score(levels), obs, terminal=False)
        action = self.baseline(levels) if self.baseline is not None else self._choose(obs)
        self._pending = (obs, action)
        return action

    def learn_pending(self) -> None:
        """Learn the queued transitions (the node calls this after publishing the command)."""
        for obs, action, r, next_obs, terminal in self._queue:
            loss = self.learner.learn(obs, action, r, next_obs, terminal)
            self.steps += 1
            if loss is not None:
                self._episode_losses.append(loss)
        self._queue.clear()

    def set_recovering(self, active: bool) -> None:
        """recovery/active. An episode still open when recovery ends saw no crash state: it is truncated."""
        if self.recovering and not active:
            if self._pending is not None:
                self.truncate()
            self._no_state_yet = True  # the next episode starts
        self.recovering = active

    def truncate(self) -> None:
        """Cut the running episode short without a crash (time limit): drop the unfinished action."""
        self.learn_pending()
        if self._pending is not None:
            self.truncated_episodes += 1
        self._pending = None
        self._episode_start = None
        self._no_state_yet = True
        self._episode_losses = []

    @property
    def stats_count(self) -> int:
        """Episodes in the current progress mean (at most stats_window)."""
        return len(self._durations)

    def stats(self) -> EpisodeStats:
        mean = float(np.mean(self._durations)) if self._durations else math.nan
        return EpisodeStats(self.episode, self.epsilon, self.last_duration, mean, self.last_loss, self.steps)

    def _choose(self, obs) -> int:
        if self.learning and self.rng.random() < self.epsilon:
            return int(self.rng.integers(N_ACTIONS))
        return self.learner.greedy(obs)

    def reward_per_step(self) -> dict[str, float]:
        """{reward name: mean reward per completed transition so far} (NaN before the first)."""
        return {name: total / self.scored_steps if self.scored_steps else math.nan
                for name, total in self.reward_sums.items()}

    def _score(self, next_levels) -> float:
        """Add the pending transition's reward under every reward to the sums; return the configured one's."""
        action = self._pending[1]
        rewards = {name: reward(action, next_levels) for name, reward in REWARDS.items()}
        for name, r in rewards.items():
            self.reward_sums[name] += r
        self.scored_steps += 1
        return rewards[self.config.reward]  # = self.reward(action, next_levels), computed once

    def _enqueue(self, r: float, next_obs, terminal: bool) -> None:
        if not self.learning:
            return
        obs, action = self._pending
        if next_obs is None:  # terminal: the target ignores the next state
            next_obs = np.zeros_like(obs) if isinstance(obs, np.ndarray) else 0
        self._queue.append((obs, action, r, next_obs, terminal))

    def _end_episode(self, now: float) -> None:
        self.last_duration = now - self._episode_start
        self._durations.append(self.last_duration)
        self.last_loss = float(np.mean(self._episode_losses)) if self._episode_losses else math.nan
        self.episode += 1
        self._pending = None
        self._episode_start = None
        self._no_state_yet = False  # until the recovery ends: further crash states are this crash's
        self._episode_losses = []

    # --- checkpoints -------------------------------------------------------------------------------------------

    def metadata(self) -> dict:
        return {
            "algorithm": self.config.algorithm,
            "hyperparameters": asdict(self.config),
            "episode": self.episode,
            "epsilon": self.epsilon,
            "steps": self.steps,
            "state_encoding": STATE_ENCODING_VERSION,
            "run_id": self.run_id,
        }

    def save(self, path, overwrite: bool = False) -> None:
        """Write the learner atomically; refuses a file of another run unless overwrite=True."""
        self.learn_pending()
        payload, learner_meta = self.learner.state()
        checkpoint.save(path, KIND_OF[self.config.algorithm], {**self.metadata(), **learner_meta}, payload,
                        overwrite=overwrite)

    @classmethod
    def load(cls, path, config: AgentConfig) -> "AgentCore":
        """An agent continuing the run saved at `path`, with `config`'s (compatible) hyperparameters.

        Refuses (CheckpointError) a file of the other algorithm, another state encoding or, for
        a DQN, another network shape, input or mode.
        """
        meta, payload = checkpoint.load(path, KIND_OF[config.algorithm])
        if meta.get("state_encoding") != STATE_ENCODING_VERSION:
            raise checkpoint.CheckpointError(
                f"{path}: state encoding version {meta.get('state_encoding')!r}, this code uses "
                f"{STATE_ENCODING_VERSION}; the learned values do not fit"
            )
        saved = meta.get("hyperparameters", {})
        if config.algorithm == "dqn":
            ours = asdict(config)
            ours["hidden"] = list(ours["hidden"])
            diff = [
                f"{k}: file {saved.get(k)!r}, asked {ours[k]!r}" for k in DQN_ARCHITECTURE if saved.get(k) != ours[k]
            ]
            if diff:
                raise checkpoint.CheckpointError(f"{path}: the saved network does not match ({'; '.join(diff)})")
        core = cls(config, run_id=meta.get("run_id"))
        try:
            core.learner.restore(payload, meta)
        except (KeyError, ValueError, RuntimeError) as e:
            raise checkpoint.CheckpointError(f"{path}: unusable checkpoint contents ({e})") from None
        core.episode = int(meta.get("episode", 0))
        core.steps = int(meta.get("steps", 0))
        return core


def load_or_create(path, config: AgentConfig, overwrite: bool = False) -> tuple[AgentCore, bool]:
    """(core, loaded): continue the run saved at `path` if there is one, else a new run.

    With overwrite=True an existing file is ignored and will be replaced by the first save;
    without it, a file that cannot be continued raises CheckpointError (and stays untouched).
    """
    if Path(path).exists() and not overwrite:
        return AgentCore.load(path, config), True
    return AgentCore(config), False


def default_checkpoint_name(algorithm: str) -> str:
    return f"agent_{algorithm}.npz" if algorithm == "qlearning" else f"agent_{algorithm}.pt"
