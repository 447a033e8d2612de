"""AgentCore: the one place where the per-tick agent logic lives (no ROS).

The agent node and the headless runner both drive it, one call per learning state:

    core = AgentCore(AgentConfig(algorithm="dqn"))
    action = core.act(levels, crash, ranges, now, ages)   # None on a crash state or while recovering
    ...publish the action...
    core.learn_pending()                            # learn after the command is out (act also flushes first)
    core.set_recovering(True / False)               # from recovery/active

Episodes: an episode starts at the first non-crash state after recovery and ends at the next
crash state, whose transition is learned as terminal (no bootstrap). A transition whose next
state was seen is always learned with bootstrapping; when an episode is cut short without a
crash (time limit, `truncate`), only the action whose outcome was never seen is dropped, and
the episode counts neither as a crash nor for the epsilon schedule.
"""
import functools
import math
import uuid
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent_config import (  # noqa: F401 - the agent's public names, importable from here
    ALGORITHMS,
    ARCHITECTURE,
    ARCHITECTURE_BEFORE,
    DQN_ARCHITECTURE,
    KIND_OF,
    LEARNER,
    POLICIES,
    AgentConfig,
)
from qpicar_ros.learning.baselines import BASELINES, reactive_action
from qpicar_ros.learning.greedy_dqn import GreedyQNetwork
from qpicar_ros.learning.observation import (
    CAR_OBSERVATION,
    RANGE_INPUTS,
    STATE_ENCODING_VERSION,
    ObservationHistory,
    level_vector,
    range_vector,
    table_index,
)
from qpicar_ros.learning.policy_search import PolicySearchLearner
from qpicar_ros.learning.qlearning import N_ACTIONS, QTableLearner
from qpicar_ros.learning.reward import REWARDS, task_reward


@dataclass(frozen=True)
class EpisodeStats:
    episode: int  # finished (crashed) episodes so far
    epsilon: float  # for the next episode
    duration: float  # crash-free duration of the last episode, s
    mean_duration: float  # mean over the last stats_window episodes, s
    loss: float  # mean loss of the last episode's learning steps (NaN for none)
    steps: int  # transitions learned so far


class AgentCore:
    def __init__(self, config: AgentConfig, run_id: str | None = None, greedy: bool = False):
        """greedy: a DQN that only acts (learn=false), from numpy copies of the weights load() restores."""
        self.config = config
        self.run_id = run_id or uuid.uuid4().hex
        self.rng = np.random.default_rng(config.seed)
        if config.algorithm == "dqn" and greedy:
            self.learner = GreedyQNetwork(config.dqn_config())  # no torch: its seconds of import (issue 23)
        elif config.algorithm == "dqn":
            import torch  # here, not at the top: a Q-table or cem agent never pays its seconds of import

            from qpicar_ros.learning.dqn import DQNLearner

            torch.set_num_threads(1)  # a 5-15-3 net is fastest single-threaded; the car has few cores
            self.learner = DQNLearner(config.dqn_config(), config.seed, self.rng)
        elif config.algorithm == "cem":
            self.learner = PolicySearchLearner(config.cem_config(), config.cem_inputs(), self.rng,
                                               learning=config.learn and config.policy == LEARNER)
        else:
            self.learner = QTableLearner(config.qlearning_config(), self.rng)
        # A baseline drives instead of the learner (its own Generator from the agent's seed) and learns nothing.
        self.baseline = BASELINES[config.policy](config.seed) if config.policy != LEARNER else None
        self.learning = config.learn and self.baseline is None
        self.history = ObservationHistory() if config.input == "car" else None  # the car input's memory
        # What the learner learns; the sums below keep every reward at its documented weights.
        self.reward = (functools.partial(task_reward, forward=config.task_forward) if config.reward == "task"
                       else REWARDS[config.reward])
        # Every reward of every completed transition, learning or not: what a greedy run's behaviour earns per step
        # under each reward (msg_notes/agent.md compares spinning, a wall lap and the learned policies with it).
        self.reward_sums = dict.fromkeys(REWARDS, 0.0)
        self.scored_steps = 0
        # Called with ({reward name: reward}, crash) of every completed transition (evaluation's discounted returns).
        self.on_transition = None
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
        return self.schedule.value(self.episode) if self.learning and not self.learner.explores else 0.0

    @property
    def needs_ranges(self) -> bool:
        """Each state's own ranges (and, for input=car, their ages) must come with it."""
        return self.config.input in RANGE_INPUTS

    def observe(self, levels: Sequence[int], ranges: Mapping[str, float] | None = None,
                ages: Mapping[str, float] | None = None):
        if self.config.algorithm == "qlearning":
            return table_index(levels)
        if self.needs_ranges and ranges is None:
            raise ValueError(f"input={self.config.input} needs the five ranges with every state")
        if self.config.input == "car":
            if ages is None:
                raise ValueError("input=car needs the age of every range")
            observation = CAR_OBSERVATION.encode(ranges, ages, self.history)
            if self.config.cem_reactive:  # the hand-written controller's choice on the same state, one-hot
                observation = np.append(observation, np.eye(N_ACTIONS)[reactive_action(levels)])
            return observation
        if self.config.input == "ranges":
            return range_vector(ranges)
        return level_vector(levels)

    def act(self, levels: Sequence[int], crash: bool, ranges: Mapping[str, float] | None = None,
            now: float = 0.0, ages: Mapping[str, float] | None = None) -> int | None:
        """The action for this state, or None (crash state: learn the terminal step; recovering: drop)."""
        self.learn_pending()
        if crash:
            if self._pending is not None:
                self._enqueue(self._score(levels, crash=True), None, terminal=True)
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
        if self._pending is None and self.history is not None:
            self.history.reset()  # a new episode: no previous state or action
        obs = self.observe(levels, ranges, ages)
        self._no_state_yet = False
        if self._pending is None:
            self._episode_start = now
        else:
            self._enqueue(self._score(levels), obs, terminal=False)
        action = self.baseline(levels) if self.baseline is not None else self._choose(obs, levels)
        self._pending = (obs, action)
        if self.history is not None:
            self.history.push(obs, action)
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

    def _choose(self, obs, levels) -> int:
        if self.learning and not self.learner.explores and self.rng.random() < self.epsilon:
            # guided exploration: half the exploratory actions are the reactive controller's (its data shows
            # the learner what driving longer looks like), the other half uniform (what the alternatives do)
            if self.config.exploration == "reactive" and self.rng.random() < 0.5:
                return reactive_action(levels)
            return int(self.rng.integers(N_ACTIONS))
        return self.learner.greedy(obs)

    def reward_per_step(self) -> dict[str, float]:
        """{reward name: mean reward per completed transition so far} (NaN before the first)."""
        return {name: total / self.scored_steps if self.scored_steps else math.nan
                for name, total in self.reward_sums.items()}

    def _score(self, next_levels, crash: bool = False) -> float:
        """Add the pending transition's reward under every reward to the sums; return the configured one's."""
        action = self._pending[1]
        rewards = {name: reward(action, next_levels, crash) for name, reward in REWARDS.items()}
        for name, r in rewards.items():
            self.reward_sums[name] += r
        self.scored_steps += 1
        if self.on_transition is not None:
            self.on_transition(rewards, crash)
        return self.reward(action, next_levels, crash)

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
        greedy = config.algorithm == "dqn" and not config.learn  # the torch network's actions without torch
        try:
            meta, payload = checkpoint.load(path, KIND_OF[config.algorithm], tensors=not greedy)
        except checkpoint.KindMismatch as err:  # e.g. a DQN file evaluated with the default algorithm: name the fix
            fits = [name for name, kind in KIND_OF.items() if kind == err.found]
            if not fits:
                raise
            raise checkpoint.CheckpointError(f"{err}: start the agent with algorithm {fits[0]} "
                                             f"(agent.algorithm:={fits[0]} in a launch)") from None
        if meta.get("state_encoding") != STATE_ENCODING_VERSION:
            raise checkpoint.CheckpointError(
                f"{path}: state encoding version {meta.get('state_encoding')!r}, this code uses "
                f"{STATE_ENCODING_VERSION}; the learned values do not fit"
            )
        saved = meta.get("hyperparameters", {})
        ours = asdict(config)
        ours["hidden"] = list(ours["hidden"])
        diff = [f"{k}: file {saved.get(k, ARCHITECTURE_BEFORE.get(k))!r}, asked {ours[k]!r}"
                for k in ARCHITECTURE.get(config.algorithm, ()) if saved.get(k, ARCHITECTURE_BEFORE.get(k)) != ours[k]]
        if diff:
            raise checkpoint.CheckpointError(f"{path}: the saved network or policy does not match ({'; '.join(diff)})")
        core = cls(config, run_id=meta.get("run_id"), greedy=greedy)
        try:
            core.learner.restore(payload, meta)
        except KeyError as e:  # str(e) alone read "('optimizer')" (issue 22): name the field, as check_values does
            raise checkpoint.CheckpointError(f"{path}: field {e.args[0]!r} is missing: not a complete "
                                             f"{config.algorithm} checkpoint") from None
        except (ValueError, RuntimeError) as e:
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
    return f"agent_{algorithm}.pt" if algorithm == "dqn" else f"agent_{algorithm}.npz"
