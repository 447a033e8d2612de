"""The headless simulator as a Gymnasium environment (gymnasium is an optional extra; msg_notes/report.md).

    env = QPiCarEnv(observation="levels")      # or "ranges", or "car"
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(1)   # 0 left, 1 forward, 2 right

One step is one control period of the World with the action's Twist (CarModel.action_twist). The observation is
what the agent node's learner sees: the five levels (-1..2), the five ranges scaled by the sonar's max range to [0,
1], or the car observation (ranges, previous ranges, reading ages from the capture times, last two actions;
CAR_OBSERVATION, encoded by the agent core's own function) (qpicar_ros.learning.observation). The reward is the
agent parameter `reward`'s (qpicar_ros.learning.reward.REWARDS, from `parameters` as for the agent node: {"agent":
{"reward": "original"}}). The World's readings go through the nodes' own tick path (qpicar_ros.core.tick.ControlTick:
the same SonarInputs, crash rule and RecoveryController as the discretiser and recovery nodes; the agent's part is
the caller's). An episode terminates on the report's crash rule (discretise.is_crash, decided by the same
RecoveryController as the recovery node) and is truncated after `time_limit` simulated seconds.

reset() after a crash runs the report's recovery inside the World (stop, three random reverse steps, stop) and
the next episode starts where the car stands then, as in the experiment; the first reset, a reset with a seed,
one after a truncation, or options={"random_pose": True} put the car at a random collision-free pose instead.
"""
import dataclasses

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from qpicar_ros.core.discretise import Thresholds
from qpicar_ros.core.layout import STATE_SENSORS
from qpicar_ros.core.recovery import RecoveryConfig, RecoveryController
from qpicar_ros.core.tick import ControlTick, RecoverySide, StateSide
from qpicar_ros.learning.observation import CAR_OBSERVATION, INPUTS, ObservationHistory, level_vector, range_vector
from qpicar_ros.learning.reward import REWARDS
from sim_bridge.headless import GraphConfig
from sim_bridge.world import World, WorldConfig

ENV_ID = "QPiCar-v0"
# Bounds on loops that wait for the World: a sensor that never reads, or a car crashing again on every recovery.
MAX_WAIT_TICKS = 100
MAX_RECOVERIES = 20


class QPiCarEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, observation: str = "levels", time_limit: float = 600.0, world_config: WorldConfig | None = None,
                 thresholds: Thresholds | None = None, recovery_config: RecoveryConfig | None = None,
                 reward_scale: float = 1.0, parameters: dict | None = None):
        if observation not in INPUTS:
            raise ValueError(f"observation must be one of {INPUTS}, got {observation!r}")
        if not time_limit > 0:
            raise ValueError(f"time_limit must be positive, got {time_limit}")
        self.observation_kind = observation
        self.time_limit = float(time_limit)
        self.reward_scale = float(reward_scale)
        # The sim graph's parameters ({node: {parameter: value}} over config/*.yaml, as HeadlessRun takes them);
        # world_config, thresholds and recovery_config replace their parts.
        graph = GraphConfig.of(parameters)
        self.reward_name = graph.agent.reward
        self.reward = REWARDS[self.reward_name]
        self.world = World(world_config or graph.sim.world, seed=None)
        self.car = self.world.car
        self.thresholds = thresholds or graph.discretiser.thresholds
        self.recovery_config = recovery_config or dataclasses.replace(graph.recovery.recovery,
                                                                      thresholds=self.thresholds, car=self.car)
        if self.recovery_config.thresholds != self.thresholds:
            raise ValueError("recovery_config.thresholds must equal thresholds: one crash rule for both")
        self.stale_timeouts = (graph.discretiser.stale_timeout, graph.recovery.stale_timeout)
        self.action_space = spaces.Discrete(3)
        self.history = ObservationHistory()  # observation="car": the last state's ranges and the last actions
        if observation == "levels":
            self.observation_space = spaces.Box(-1.0, 2.0, shape=(len(STATE_SENSORS),), dtype=np.float32)
        elif observation == "car":
            self.observation_space = spaces.Box(0.0, 2.0, shape=(CAR_OBSERVATION.size,), dtype=np.float32)
        else:
            self.observation_space = spaces.Box(0.0, 1.0, shape=(len(STATE_SENSORS),), dtype=np.float32)
        self.recovery: RecoveryController | None = None
        self.control: ControlTick | None = None  # the nodes' tick path, the agent's part played by step()
        self.tick = None  # the last tick
        self.state = None  # the last state the car sensed
        self.ranges: dict[str, float] = {}  # latest valid reading of each sonar, as the nodes keep them
        self.result = None
        self.crashed = False
        self.episode_start = 0.0

    # -- gymnasium API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """options: random_pose (see the module), recovery_seed (seed of the recovery's steerings; default: drawn
        from the env's seed)."""
        super().reset(seed=seed)
        options = options or {}
        recovered = 0
        self._reset_crashes = []
        if self.crashed and seed is None and not options.get("random_pose", False):
            recovered = self._recover()
        if recovered == 0:
            self._random_pose(seed, options.get("recovery_seed"))
        self.crashed = False
        self.episode_start = self.result.time
        self.history.reset()
        # reset_crashes: (episode start, crash time) of each crash declared while recovering, as the crash log has them
        return self._observation(), self._info(crashes_during_reset=max(recovered - 1, 0),
                                               reset_crashes=list(self._reset_crashes))

    def step(self, action):
        if self.result is None:
            raise RuntimeError("call reset() before step()")
        if self.crashed:
            raise RuntimeError("the episode ended in a crash: call reset() (it runs the recovery)")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0, 1 or 2, got {action!r}")
        if self.observation_kind == "car":
            self.history.push(self._observation(), int(action))
        self._advance(self.car.action_twist(int(action)))
        self._wait_for_a_state()
        crash = self.tick.crash
        self.crashed = crash is not None
        truncated = not self.crashed and self.result.time - self.episode_start >= self.time_limit - 1e-9
        info = self._info()
        if self.crashed:
            info["crash_free_duration"] = crash.duration
        reward = self.reward(int(action), self.state.levels) * self.reward_scale
        return self._observation(), reward, self.crashed, truncated, info

    # -- the World, through the nodes' tick ------------------------------------------------------------------
    def _advance(self, command: tuple[float, float]) -> None:
        self.result = self.world.step(*command)
        self._sense()

    def _sense(self) -> None:
        cfg = self.world.config
        self.tick = self.control.sense(self.result.readings, cfg.sonar_min_range, cfg.sonar_max_range,
                                       self.result.time, self.result.capture_times)
        if self.tick.state is not None:
            self.state = self.tick.state
            self.ranges = {**self.ranges, **self.tick.ranges}

    def _wait_for_a_state(self) -> None:
        """Until the agent's turn (or a crash): a sonar without a valid reading stops the car, as the nodes do."""
        for _ in range(MAX_WAIT_TICKS):
            if self.tick.agent_turn or self.tick.crash is not None:
                return
            self._advance(self.control.pick(self.tick, None))
        raise RuntimeError(f"a sonar gave no valid reading in {MAX_WAIT_TICKS} ticks")

    def _random_pose(self, seed: int | None, recovery_seed: int | None) -> None:
        if seed is not None:  # a seeded reset starts a fresh World: its clock from 0 too, so runs repeat exactly
            self.world = World(self.world.config, seed=seed)
        self.result = self.world.reset()
        if recovery_seed is None:
            recovery_seed = int(self.np_random.integers(2**63))
        # A new episode from a new pose: fresh sonar inputs and recovery, its first tick starting the episode.
        self.recovery = RecoveryController(self.recovery_config, seed=recovery_seed)
        self.control = ControlTick(StateSide(self.thresholds, self.stale_timeouts[0]),
                                   RecoverySide(self.recovery, self.stale_timeouts[1]))
        self.state, self.ranges = None, {}
        self._sense()
        self._wait_for_a_state()

    def _recover(self) -> int:
        """Run the recovery after the crash of the last step; the number of recoveries run, 0 if it gave up.

        The recovery ends on the first tick where the controller hands the car back (the agent's turn); a crash
        declared on that state starts another recovery, as on the real car.
        """
        recoveries = 1
        for _ in range(MAX_RECOVERIES * 1000):
            self._advance(self.control.pick(self.tick, None))  # the crash tick's stop, then recovery's commands
            if self.tick.crash is not None:
                crash = self.tick.crash
                self._reset_crashes.append((crash.crash_time - crash.duration, crash.crash_time))
                recoveries += 1
                if recoveries > MAX_RECOVERIES:
                    return 0
            if self.tick.agent_turn:
                return recoveries
        return 0

    def _observation(self) -> np.ndarray:
        if self.observation_kind == "levels":
            return level_vector(self.state.levels)
        if self.observation_kind == "car":
            t, captured = self.result.time, self.result.capture_times or {}
            ages = {name: t - captured.get(name, t) for name in STATE_SENSORS}
            return CAR_OBSERVATION.encode(self.ranges, ages, self.history)
        return range_vector(self.ranges)

    def _info(self, **extra) -> dict:
        x, y, yaw = self.result.pose
        return {"time": self.result.time, "contact": self.result.contact, "pose": (x, y, yaw),
                "ranges": dict(self.ranges), **extra}


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="sim_bridge.gym_env:QPiCarEnv")
