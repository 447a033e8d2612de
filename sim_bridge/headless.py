"""The training graph without ROS: the same core classes as the nodes, one plain loop (msg_notes/experiment.md).

    run = HeadlessRun(overrides)            # {node: {parameter: value}}, as the launcher takes them
    run.run_until(75 * 60.0)                # simulated seconds
    run.close()                             # saves the checkpoint (learning runs)

One iteration is one tick of the lockstep protocol of msg_notes/topics.md:
the World's readings (what the sim node publishes) go through the one tick
path of the nodes (qpicar_ros.core.tick.ControlTick: the discretiser's, the
recovery node's and the agent node's parts, their SonarInputs, crash rule,
RecoveryController with its crash log, RecoveryGate and AgentCore); exactly
one command drives the World one control period. Every
parameter comes from the same place as the nodes': config/<node>.yaml
under the caller's overrides (qpicar_ros.core.graphs.node_parameters).
"""
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from qpicar_ros.core import graphs
from qpicar_ros.core.crashlog import CrashLogWriter
from qpicar_ros.core.node_params import AgentNodeParams, DiscretiserParams, RecoveryParams
from qpicar_ros.core.params import build
from qpicar_ros.core.paths import CRASH_LOG_NAME, in_data_dir
from qpicar_ros.core.recovery import RecoveryController
from qpicar_ros.core.tick import ControlTick, RecoverySide, StateSide
from qpicar_ros.learning.agent import AgentConfig, default_checkpoint_name, load_or_create
from qpicar_ros.learning.scalar_log import EpisodeScalars, ScalarLogger
from sim_bridge.reports.driving_metrics import DrivingLog
from sim_bridge.sim_params import SimParams
from sim_bridge.world import World

GRAPH = "sim"


def graph_parameters(overrides: Mapping[str, Mapping] | None = None, graph: str = GRAPH) -> dict[str, dict]:
    """Every node's parameters as the launcher would hand them to the node: config YAML, graph, overrides."""
    overrides = overrides or {}
    return {spec.name: graphs.node_parameters(spec, overrides.get(spec.name)) for spec in graphs.graph(graph)}


@dataclass(frozen=True)
class GraphConfig:
    """The dataclasses the sim graph's nodes declare, built from the same parameters (qpicar_ros/core/params.py)."""

    sim: SimParams
    discretiser: DiscretiserParams
    recovery: RecoveryParams
    agent: AgentConfig
    agent_node: AgentNodeParams

    @classmethod
    def of(cls, overrides: Mapping[str, Mapping] | None = None, parameters: Mapping[str, Mapping] | None = None
           ) -> "GraphConfig":
        """parameters: graph_parameters(overrides), where the caller has them (each call reads four YAML files)."""
        p = graph_parameters(overrides) if parameters is None else parameters
        return cls(build(SimParams, p["sim"]), build(DiscretiserParams, p["discretiser"]),
                   build(RecoveryParams, p["recovery"]), build(AgentConfig, p["agent"]),
                   build(AgentNodeParams, p["agent"]))


class HeadlessRun:
    """One training (or greedy evaluation) run of the sim graph's cores, tick by tick."""

    def __init__(self, overrides: Mapping[str, Mapping] | None = None):
        self.params = graph_parameters(overrides)
        self.config = c = GraphConfig.of(parameters=self.params)
        self.world = World(c.sim.world, seed=c.sim.seed)
        self.writer = CrashLogWriter(in_data_dir(c.recovery.crash_log, CRASH_LOG_NAME))
        self.recovery = RecoveryController(c.recovery.recovery, seed=c.recovery.seed,
                                           first_episode=self.writer.last_episode + 1)
        self.agent_config = c.agent
        self.checkpoint = in_data_dir(c.agent_node.checkpoint, default_checkpoint_name(c.agent.algorithm))
        self.overwrite = c.agent_node.overwrite
        self.agent, _ = load_or_create(self.checkpoint, self.agent_config, self.overwrite)
        self.curves = EpisodeScalars(ScalarLogger(c.agent_node.tensorboard_dir), self.agent)  # as the agent node's
        # The discretiser's, the recovery node's and the agent node's parts of the tick, in one loop.
        self.control = ControlTick(StateSide(c.discretiser.thresholds, c.discretiser.stale_timeout),
                                   RecoverySide(self.recovery, c.recovery.stale_timeout, self.writer),
                                   self.agent, c.agent_node.car, c.agent_node.ranges_window,
                                   on_episode=self.curves.episode_ended)
        self.result = self.world.reset()
        self.log = DrivingLog()  # poses, driving actions and crash points: the driving metrics and the pictures
        self.log.pose(self.result.time, *self.result.pose)

    @property
    def sim_time(self) -> float:
        return self.result.time

    # What the tick counted: crashes, their mean crash-free duration, ticks nobody commanded; the discretiser's input.
    crashes = property(lambda self: self.control.crashes)
    mean_duration = property(lambda self: self.control.mean_duration)
    stale_ticks = property(lambda self: self.control.stale_ticks)
    state_input = property(lambda self: self.control.state_side.input)

    def tick(self) -> None:
        """One control period: the World's readings through the tick (qpicar_ros/core/tick.py), its command to it."""
        cfg = self.world.config
        crashes = self.control.crashes
        result = self.result
        command = self.control.run(result.readings, cfg.sonar_min_range, cfg.sonar_max_range, result.time,
                                   result.capture_times)  # each reading stamped with its capture time, as the sim
        if self.control.recovery_side.last_log_error is not None:  # a run whose log misses rows is worthless
            raise self.control.recovery_side.last_log_error
        # Without a fresh set (a sensor stale or not seen yet) the command is the discretiser's stop: the lockstep
        # sim would wait for its timeout and then advance with a zero command, the same stop.
        if self.control.crashes != crashes:  # the crash rule fired on the readings taken where the car stands
            self.log.crash(self.result.time)
        self.result = self.world.step(*command)
        self.log.command(*command)
        self.log.pose(self.result.time, *self.result.pose)

    def run_until(self, t_end: float, progress: Callable[[float, int, float], None] | None = None,
                  every_ticks: int = 500) -> None:
        """Tick until the simulated clock reaches t_end (s); progress(sim_time, crashes, mean_duration)."""
        ticks = 0
        # The clock is a float sum of periods: stop at the tick nearest t_end, not one past it.
        while self.result.time < t_end - 0.5 * self.world.config.control_period:
            self.tick()
            ticks += 1
            if progress is not None and ticks % every_ticks == 0:
                progress(self.result.time, self.crashes, self.mean_duration)

    def close(self) -> None:
        """Save the learner, as the agent node does at shutdown; a greedy evaluation writes nothing."""
        self.curves.close()
        if self.agent_config.learn and self.agent.steps:
            self.agent.save(self.checkpoint, overwrite=self.overwrite)
