"""The agent's hyperparameters (AgentConfig), each an agent node parameter, and what they choose between."""
from collections.abc import Mapping
from dataclasses import dataclass

from qpicar_ros.core import params
from qpicar_ros.learning.baselines import BASELINES
from qpicar_ros.learning.dqn_config import ACTIVATIONS, MODES, N_INPUTS, DQNConfig
from qpicar_ros.learning.observation import CAR_OBSERVATION, INPUTS
from qpicar_ros.learning.policy_search import CEMConfig
from qpicar_ros.learning.qlearning import QLearningConfig
from qpicar_ros.learning.reward import DEFAULT_REWARD, REWARDS, TASK_FORWARD
from qpicar_ros.learning.schedule import EpsilonSchedule

ALGORITHMS = ("qlearning", "dqn", "cem")
# cem_reactive: the inputs after the car observation, one per action in action order, 1 for the reactive baseline's
REACTIVE_INPUTS = ("reactive.left", "reactive.forward", "reactive.right")
N_REACTIVE = len(REACTIVE_INPUTS)
EXPLORATIONS = ("uniform", "reactive")
LEARNER = "learner"
POLICIES = (LEARNER, *BASELINES)  # what picks the actions: the algorithm's learner, or a fixed baseline
KIND_OF = {"qlearning": "qtable", "dqn": "dqn", "cem": "policy"}
# A DQN checkpoint only fits a network of the same shape and optimiser, a cem checkpoint a policy of its shape.
DQN_ARCHITECTURE = ("dqn_mode", "activation", "hidden", "input")
ARCHITECTURE = {"dqn": DQN_ARCHITECTURE, "cem": ("cem_hidden", "cem_reactive")}
# What a checkpoint written before a field of ARCHITECTURE existed was: the linear cem policy on input=car alone.
ARCHITECTURE_BEFORE = {"cem_hidden": 0, "cem_reactive": False}


@dataclass(frozen=True)
class AgentConfig:
    """Every agent hyperparameter, each an agent node parameter (qpicar_ros/core/params.py) of the field's name.

    The learners' defaults are read from their own configs (QLearningConfig, DQNConfig): one place each.
    """

    algorithm: str = params.field("qlearning", "qlearning (the report's 243 x 3 Q-table), dqn, or cem (policy "
                                  "search: a linear policy over input=car, cross-entropy method)", choices=ALGORITHMS)
    policy: str = params.field(LEARNER, "what drives: learner (the algorithm's policy) or a fixed baseline of "
                               "qpicar_ros.learning.baselines (random, full_left, reactive; never learns)",
                               choices=POLICIES)
    reward: str = params.field(DEFAULT_REWARD, "report_text (forward earns the most, turns the same, a wall "
                               "penalty), original (the original code's state-only reward) or task (time without "
                               "a crash, then forward driving: what DQN on input=car learns; cem logs it)",
                               choices=tuple(REWARDS))
    task_forward: float = params.field(TASK_FORWARD, "reward=task: what a control step driven straight ahead earns "
                                       "on top of the step's own (the crash charge stays; msg_notes/car_learner.md)",
                                       low=0.0, high=100.0)
    learn: bool = params.field(True, "true: learn (epsilon-greedy); false: greedy evaluation of the loaded policy, "
                               "no updates")
    seed: int = params.field(0, "seed of exploration, tie-breaking, network initialisation and replay sampling",
                             low=0, high=2**31 - 1)
    epsilon_start: float = params.field(0.7, "epsilon of the first episode", low=0.0, high=1.0)
    epsilon_decay: float = params.field(0.005, "subtracted from epsilon after every episode", low=0.0, high=1.0)
    epsilon_min: float = params.field(0.005, "floor of epsilon", low=0.0, high=1.0)
    exploration: str = params.field("uniform", "what an exploratory (epsilon) action is: uniform (the report's) or "
                                    "reactive (half of them the reactive controller's, half uniform)",
                                    choices=EXPLORATIONS)
    stats_window: int = params.field(10, "episodes in the progress mean", low=1, high=100_000)
    q_learning_rate: float = params.field(QLearningConfig.learning_rate, "Q-learning alpha", low=0.0, high=1.0)
    q_gamma: float = params.field(QLearningConfig.gamma, "Q-learning discount", low=0.0, high=1.0)
    dqn_mode: str = params.field(DQNConfig.mode, "thesis (online SGD, no replay, as the report) or modern (replay, "
                                 "Double DQN, Huber, Adam)", choices=MODES)
    activation: str = params.field(DQNConfig.activation, "hidden-layer activation of the DQN", choices=ACTIVATIONS)
    input: str = params.field("levels", "learner input: levels (the five levels, as the report), ranges (five "
                              "ranges / 2.55 m; dqn) or car (ranges, previous ranges, reading ages, last actions; "
                              "cem)", choices=INPUTS)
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
    train_frequency: int = params.field(DQNConfig.train_frequency, "modern: one mini-batch step every this many "
                                        "transitions (1: every transition)", low=1, high=10_000)
    learning_starts: int = params.field(DQNConfig.learning_starts, "modern: transitions collected before the first "
                                        "mini-batch", low=0, high=10_000_000)
    max_grad_norm: float = params.field(DQNConfig.max_grad_norm, "modern: gradient-norm clipping", low=1e-6,
                                        high=1e6)
    n_step: int = params.field(DQNConfig.n_step, "modern: learn n-step returns (1: one-step TD, as the report)",
                               low=1, high=1000)
    cem_population: int = params.field(CEMConfig.population, "cem: candidates per generation", low=2, high=10_000)
    cem_elite: int = params.field(CEMConfig.elite, "cem: best candidates the next generation is fitted to", low=1,
                                  high=10_000)
    cem_initial_std: float = params.field(CEMConfig.initial_std, "cem: standard deviation of the first "
                                          "generation's weights", low=1e-6, high=1e3)
    cem_noise: float = params.field(CEMConfig.noise, "cem: added to the elite's weight variance every generation",
                                    low=0.0, high=1e3)
    cem_candidate_steps: int = params.field(CEMConfig.candidate_steps, "cem, learning: a candidate drives until "
                                            "its first crash or this many control steps", low=1, high=10_000_000)
    cem_hidden: int = params.field(CEMConfig.hidden, "cem: hidden tanh units of the policy (0: linear, the "
                                   "committed policy); a checkpoint only fits the count it was trained with",
                                   low=0, high=1000)
    cem_reactive: bool = params.field(False, "cem: the policy's input adds the reactive baseline's action on the "
                                      "state's levels (one-hot): a policy learned on top of the hand-written one; a "
                                      "checkpoint only fits the setting it was trained with")

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        for name, allowed in (("algorithm", ALGORITHMS), ("dqn_mode", MODES), ("activation", tuple(ACTIVATIONS)),
                              ("input", INPUTS), ("policy", POLICIES), ("reward", tuple(REWARDS)),
                              ("exploration", EXPLORATIONS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        if self.algorithm == "qlearning" and self.input != "levels":
            raise ValueError("the Q-table indexes levels; input=ranges needs algorithm=dqn")
        if self.algorithm == "cem" and self.input != "car":
            raise ValueError("the cem policy takes input=car")
        if self.cem_reactive and self.algorithm != "cem":
            raise ValueError("cem_reactive is the cem policy's input; algorithm=cem")
        self.schedule()
        self.dqn_config()
        self.cem_config()

    def schedule(self) -> EpsilonSchedule:
        return EpsilonSchedule(self.epsilon_start, self.epsilon_decay, self.epsilon_min)

    def qlearning_config(self) -> QLearningConfig:
        return QLearningConfig(learning_rate=self.q_learning_rate, gamma=self.q_gamma)

    def dqn_config(self) -> DQNConfig:
        return DQNConfig(
            mode=self.dqn_mode, activation=self.activation, hidden=self.hidden,
            learning_rate=self.dqn_learning_rate, gamma=self.dqn_gamma, target_sync_steps=self.target_sync_steps,
            reward_scale=self.reward_scale, buffer_size=self.buffer_size, batch_size=self.batch_size,
            train_frequency=self.train_frequency,
            learning_starts=self.learning_starts, max_grad_norm=self.max_grad_norm, n_step=self.n_step,
            n_inputs=CAR_OBSERVATION.size if self.input == "car" else N_INPUTS,
        )

    def cem_input_names(self) -> tuple[str, ...]:
        """The cem policy's inputs: the car observation's, and with cem_reactive the reactive action's one-hot."""
        return (*CAR_OBSERVATION.names(), *(REACTIVE_INPUTS if self.cem_reactive else ()))

    def cem_inputs(self) -> int:
        return len(self.cem_input_names())

    def cem_config(self) -> CEMConfig:
        return CEMConfig(population=self.cem_population, elite=self.cem_elite, initial_std=self.cem_initial_std,
                         noise=self.cem_noise, candidate_steps=self.cem_candidate_steps, hidden=self.cem_hidden)

    @classmethod
    def from_mapping(cls, values: Mapping) -> "AgentConfig":
        """An AgentConfig from any mapping of parameters (params.build); unknown keys are ignored."""
        return params.build(cls, values)
