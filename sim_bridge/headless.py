"""The training graph without ROS: the same core classes as the nodes, one plain loop (msg_notes/experiment.md).

    run = HeadlessRun(overrides)            # {node: {parameter: value}}, as the launcher takes them
    run.run_until(75 * 60.0)                # simulated seconds
    run.close()                             # saves the checkpoint (learning runs)

One iteration is one tick of the lockstep protocol of msg_notes/topics.md:
the World's readings (what the sim node publishes) go through the nodes'
SonarInput (REP 117 validation, complete fresh sets, staleness) to the
discretiser's levels and crash rule, to the RecoveryController (its crash
rows go to the crash log, as the recovery node writes them) and to the
AgentCore; exactly one command drives the World one control period. Every
parameter comes from the same place as the nodes': config/<node>.yaml
under the caller's overrides (qpicar_ros.graphs.node_parameters).
"""
import math
from collections.abc import Callable, Mapping

from qpicar_ros import graphs
from qpicar_ros.crashlog import CrashLogWriter
from qpicar_ros.discretise import is_crash, levels
from qpicar_ros.layout import RECOVERY_SENSORS, SONAR_NAMES, STATE_SENSORS
from qpicar_ros.learning.agent import AgentConfig, default_checkpoint_name, load_or_create
from qpicar_ros.node_params import AgentNodeParams, DiscretiserParams, RecoveryParams
from qpicar_ros.params import build
from qpicar_ros.paths import CRASH_LOG_NAME, in_data_dir
from qpicar_ros.recovery import RecoveryController
from qpicar_ros.sonar_input import SonarInput
from sim_bridge.sim_params import SimParams
from sim_bridge.world import World

GRAPH = "sim"


def graph_parameters(overrides: Mapping[str, Mapping] | None = None, graph: str = GRAPH) -> dict[str, dict]:
    """Every node's parameters as the launcher would hand them to the node: config YAML, graph, overrides."""
    overrides = overrides or {}
    return {spec.name: graphs.node_parameters(spec, overrides.get(spec.name)) for spec in graphs.graph(graph)}


class HeadlessRun:
    """One training (or greedy evaluation) run of the sim graph's cores, tick by tick."""

    def __init__(self, overrides: Mapping[str, Mapping] | None = None):
        self.params = p = graph_parameters(overrides)
        # The dataclasses the nodes declare, from the same parameters (qpicar_ros/params.py).
        sim, disc, rec = build(SimParams, p["sim"]), build(DiscretiserParams, p["discretiser"]), \
            build(RecoveryParams, p["recovery"])
        agent = build(AgentNodeParams, p["agent"])
        self.world = World(sim.world, seed=sim.seed)
        self.thresholds = disc.thresholds
        self.writer = CrashLogWriter(in_data_dir(rec.crash_log, CRASH_LOG_NAME))
        self.recovery = RecoveryController(rec.recovery, seed=rec.seed, first_episode=self.writer.last_episode + 1)
        self.agent_config = build(AgentConfig, p["agent"])
        self.checkpoint = in_data_dir(agent.checkpoint, default_checkpoint_name(self.agent_config.algorithm))
        self.overwrite = agent.overwrite
        self.agent, _ = load_or_create(self.checkpoint, self.agent_config, self.overwrite)
        self.car = agent.car
        # The discretiser's and the recovery node's inputs: the same validation, sets and staleness.
        self.state_input = SonarInput(STATE_SENSORS, SONAR_NAMES, disc.stale_timeout)
        self.recovery_input = SonarInput(RECOVERY_SENSORS, RECOVERY_SENSORS, rec.stale_timeout)
        self.result = self.world.reset()
        self.crashes = 0
        self.durations_total = 0.0
        self.stale_ticks = 0

    @property
    def sim_time(self) -> float:
        return self.result.time

    @property
    def mean_duration(self) -> float:
        return self.durations_total / self.crashes if self.crashes else math.nan

    def tick(self) -> None:
        """One control period: sense, discretise, recovery, agent, one command to the World."""
        now = self.result.time
        cfg = self.world.config
        for name in SONAR_NAMES:  # as the sim publishes them; each input validates (REP 117) and counts
            value = self.result.readings[name]
            for sonar_input in (self.state_input, self.recovery_input):
                if name in sonar_input.health:
                    sonar_input.reading(name, value, cfg.sonar_min_range, cfg.sonar_max_range, now, now)
        state_set = self.state_input.take_fresh(now)
        recovery_set = self.recovery_input.take_fresh(now)
        was_recovering = self.recovery.active
        step = self.recovery.tick(now, recovery_set[0]) if recovery_set is not None else None
        if step is not None and step.crash is not None:
            self.writer.append(step.episode_start, step.crash.crash_time)
            self.crashes += 1
            self.durations_total += step.crash.duration
        action = None
        if state_set is not None:
            ranges = state_set[0]
            # The agent sees every state; on a crash it learns the terminal step, while recovering it drops it.
            action = self.agent.act(levels(ranges, self.thresholds), is_crash(ranges, self.thresholds), ranges, now)
            self.agent.learn_pending()
        if step is not None and step.active and not was_recovering:
            self.agent.set_recovering(True)
        if step is not None and step.ended:
            self.agent.set_recovering(False)
        if step is not None and step.command is not None:
            command = step.command
        elif action is not None:
            command = self.car.action_twist(action)
        else:
            # No fresh set (a sensor stale or not seen yet): the discretiser's stop; the lockstep sim
            # would wait for its timeout and then advance holding the last command, a stop here.
            self.stale_ticks += 1
            command = (0.0, 0.0)
        self.result = self.world.step(*command)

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
        if self.agent_config.learn and self.agent.steps:
            self.agent.save(self.checkpoint, overwrite=self.overwrite)
