"""The headless simulator as a Gymnasium environment (gymnasium is an optional extra; msg_notes/report.md).

    env = QPiCarEnv(observation="levels")      # or "ranges"
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(1)   # 0 left, 1 forward, 2 right

One step is one control period of the World with the action's Twist (CarModel.action_twist). The observation
is what the agent node's learner sees: the five levels (-1..2) or the five ranges scaled by the sonar's max
range to [0, 1] (qpicar_ros.learning.observation). The reward is the report's (qpicar_ros.learning.reward).
An episode terminates on the report's crash rule (discretise.is_crash, decided by the same RecoveryController
as the recovery node) and is truncated after `time_limit` simulated seconds.

reset() after a crash runs the report's recovery inside the World (stop, three random reverse steps, stop) and
the next episode starts where the car stands then, as in the experiment; the first reset, a reset with a seed,
one after a truncation, or options={"random_pose": True} put the car at a random collision-free pose instead.
"""
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from qpicar_ros.discretise import Thresholds, levels
from qpicar_ros.layout import SONAR_NAMES, STATE_SENSORS
from qpicar_ros.learning.observation import INPUTS, level_vector, range_vector
from qpicar_ros.learning.reward import reward
from qpicar_ros.recovery import RecoveryConfig, RecoveryController
from qpicar_ros.sonar_input import valid_range
from sim_bridge.world import World, WorldConfig

ENV_ID = "QPiCar-v0"
# Bounds on loops that wait for the World: a sensor that never reads, or a car crashing again on every recovery.
MAX_WAIT_TICKS = 100
MAX_RECOVERIES = 20


class QPiCarEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, observation: str = "levels", time_limit: float = 600.0, world_config: WorldConfig | None = None,
                 thresholds: Thresholds | None = None, recovery_config: RecoveryConfig | None = None,
                 reward_scale: float = 1.0):
        if observation not in INPUTS:
            raise ValueError(f"observation must be one of {INPUTS}, got {observation!r}")
        if not time_limit > 0:
            raise ValueError(f"time_limit must be positive, got {time_limit}")
        self.observation_kind = observation
        self.time_limit = float(time_limit)
        self.reward_scale = float(reward_scale)
        self.world = World(world_config, seed=None)
        self.car = self.world.car
        self.thresholds = thresholds or Thresholds()
        self.recovery_config = recovery_config or RecoveryConfig(thresholds=self.thresholds, car=self.car)
        if self.recovery_config.thresholds != self.thresholds:
            raise ValueError("recovery_config.thresholds must equal thresholds: one crash rule for both")
        self.action_space = spaces.Discrete(3)
        if observation == "levels":
            self.observation_space = spaces.Box(-1.0, 2.0, shape=(len(STATE_SENSORS),), dtype=np.float32)
        else:
            self.observation_space = spaces.Box(0.0, 1.0, shape=(len(STATE_SENSORS),), dtype=np.float32)
        self.recovery: RecoveryController | None = None
        self.ranges: dict[str, float] = {}  # latest valid reading of each sonar, as the nodes keep them
        self.result = None
        self.crashed = False
        self.episode_start = 0.0

    # -- gymnasium API ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        recovered = 0
        if self.crashed and seed is None and not (options or {}).get("random_pose", False):
            recovered = self._recover()
        if recovered == 0:
            self._random_pose(seed)
        self.crashed = False
        self.episode_start = self.result.time
        return self._observation(), self._info(crashes_during_reset=max(recovered - 1, 0))

    def step(self, action):
        if self.result is None:
            raise RuntimeError("call reset() before step()")
        if self.crashed:
            raise RuntimeError("the episode ended in a crash: call reset() (it runs the recovery)")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be 0, 1 or 2, got {action!r}")
        self._advance(self.car.action_twist(int(action)))
        tick = self.recovery.tick(self.result.time, self.ranges)
        self.crashed = tick.crash is not None
        state_levels = levels(self.ranges, self.thresholds)
        truncated = not self.crashed and self.result.time - self.episode_start >= self.time_limit - 1e-9
        info = self._info()
        if self.crashed:
            info["crash_free_duration"] = tick.crash.duration
        return (self._observation(), reward(state_levels) * self.reward_scale, self.crashed, truncated, info)

    # -- the World -------------------------------------------------------------------------------------------
    def _advance(self, command: tuple[float, float]) -> None:
        self.result = self.world.step(*command)
        self._sense()

    def _sense(self) -> bool:
        """Keep the latest valid reading of every sonar; True once each has given one."""
        cfg = self.world.config
        for name in SONAR_NAMES:
            distance = valid_range(self.result.readings[name], cfg.sonar_min_range, cfg.sonar_max_range)
            if distance is not None:
                self.ranges[name] = distance
        return len(self.ranges) == len(SONAR_NAMES)

    def _random_pose(self, seed: int | None) -> None:
        if seed is not None:  # a seeded reset starts a fresh World: its clock from 0 too, so runs repeat exactly
            self.world = World(self.world.config, seed=seed)
        self.result = self.world.reset()
        self.ranges = {}
        for _ in range(MAX_WAIT_TICKS):
            if self._sense():
                break
            self._advance((0.0, 0.0))  # a sonar with no valid reading yet: wait standing, as the nodes do
        else:
            raise RuntimeError(f"a sonar gave no valid reading in {MAX_WAIT_TICKS} ticks")
        self.recovery = RecoveryController(self.recovery_config, seed=int(self.np_random.integers(2**63)),
                                           start_time=self.result.time)

    def _recover(self) -> int:
        """Run the recovery after the crash of the last step; the number of recoveries run, 0 if it gave up.

        The recovery ends on the first tick where the controller hands the car back (no command); a crash
        declared on that state starts another recovery, as on the real car.
        """
        recoveries, tick = 1, None
        command = (0.0, 0.0)  # the crash tick's stop
        for _ in range(MAX_RECOVERIES * 1000):
            self._advance(command)
            tick = self.recovery.tick(self.result.time, self.ranges)
            if tick.crash is not None:
                recoveries += 1
                if recoveries > MAX_RECOVERIES:
                    return 0
            if tick.command is None:
                return recoveries
            command = tick.command
        return 0

    def _observation(self) -> np.ndarray:
        if self.observation_kind == "levels":
            return level_vector(levels(self.ranges, self.thresholds))
        return range_vector(self.ranges)

    def _info(self, **extra) -> dict:
        x, y, yaw = self.result.pose
        return {"time": self.result.time, "contact": self.result.contact, "pose": (x, y, yaw),
                "ranges": dict(self.ranges), **extra}


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="sim_bridge.gym_env:QPiCarEnv")
