"""A row through the ROS graph, in a domain of its own: every node its own process (`ros`, as `qpicar launch
sim`) or every node in this process's executor (`ros-single`), watched by a RunMonitorNode.

The sim starts last, once the other nodes listen, so its first tick finds them: a tick that the
lockstep timeout advances while a command is still on its way would start a second command chain.
"""
import time
from collections.abc import Callable
from pathlib import Path

from sim_bridge.experiment.memory import rusage_peak_kb, sample_peaks
from sim_bridge.experiment.ros_domain import PrivateDomain, claim_private_domain
from sim_bridge.experiment.specs import RunSpec

# Nodes start in a few s (the agent imports torch); a loaded machine may take much longer.
GRAPH_START_TIMEOUT = 90.0  # wall s for the nodes to come up, and at most without a /clock advance
PEAK_SAMPLE_S = 1.0  # wall s between /proc memory samples


def train_ros(spec: RunSpec, overrides: dict, progress: Callable[[float, int, float], None] | None = None,
              single: bool = False):
    """(simulated s, wall s, {pid: peak kB}, the sim's lockstep counters, the monitor's DrivingLog);
    progress(sim_time, crashes, mean)."""
    from qpicar_ros.core import graphs
    from qpicar_ros.core.node_params import ExecutorParams

    # ros-single: the nodes and the monitor on one SingleThreadedExecutor (the tick's order, every time); ros: the
    # monitor on the executor of the graph's processes (the sim's `executor`), one more reader of every tick.
    domain = claim_private_domain("single" if single else overrides["sim"].get("executor", ExecutorParams.executor))
    launch = _in_process_launcher(domain) if single else _process_launcher()
    nodes = graphs.graph("sim")
    sim_nodes = tuple(n for n in nodes if n.name == "sim")
    others = tuple(n for n in nodes if n.name != "sim")
    started = time.monotonic()
    graph_log = open(Path(overrides["recovery"]["crash_log"]).parent / "graph.log", "a")  # every node's output
    parts, peaks_kb = [], {}  # launched graphs; pid -> VmHWM
    try:
        parts.append(launch(others, {k: v for k, v in overrides.items() if k != "sim"}, domain.env, graph_log))
        _spin_until(domain, parts, lambda: domain.monitor.listeners_ready(len(others)), "the nodes to come up")
        parts.append(launch(sim_nodes, {"sim": overrides["sim"]}, domain.env, graph_log))
        _drive(spec, domain, parts, peaks_kb, graph_log.name, progress)
        _refuse_intruders(spec, domain, nodes)
    finally:
        sample_peaks(_live_pids(parts), peaks_kb)
        for g in reversed(parts):  # the sim first: nothing drives while the others save
            g.stop()
        graph_log.close()
        wall = time.monotonic() - started
        domain.close()
    if single or not peaks_kb:  # one process, or no /proc: what getrusage knows (the largest process so far)
        peaks_kb = rusage_peak_kb(children=not single)
    return domain.monitor.sim_time, wall, peaks_kb, domain.monitor.lockstep, domain.monitor.driving


def _process_launcher():
    from qpicar_ros.ros.launcher import launch_graph

    return lambda specs, overrides, env, output: launch_graph(specs, overrides, env=env, output=output)


def _in_process_launcher(domain: PrivateDomain):
    from sim_bridge.experiment.in_process import InProcessGraph

    return lambda specs, overrides, env, output: InProcessGraph(specs, overrides, domain.executor, domain.context)


def _drive(spec: RunSpec, domain: PrivateDomain, parts, peaks_kb: dict, log_name: str, progress) -> None:
    """Spin until the sim clock reaches the row's minutes; fail when a node dies or the clock stalls."""
    monitor, t_end = domain.monitor, spec.minutes * 60.0
    last_advance, last_time, last_peak = time.monotonic(), -1.0, 0.0
    while monitor.sim_time < t_end:
        domain.executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        if monitor.sim_time > last_time:
            last_advance, last_time = now, monitor.sim_time
        _check_alive(parts, monitor.sim_time, log_name)
        if now - last_advance > GRAPH_START_TIMEOUT:
            raise RuntimeError(f"{spec.name}: the sim clock has not advanced for {GRAPH_START_TIMEOUT:.0f} s")
        if now - last_peak > PEAK_SAMPLE_S:
            sample_peaks(_live_pids(parts), peaks_kb)
            last_peak = now
        if progress is not None:
            progress(monitor.sim_time, len(monitor.crashes), monitor.mean_duration)


def _refuse_intruders(spec: RunSpec, domain: PrivateDomain, nodes) -> None:
    intruders = sorted(set(domain.monitor.foreign_nodes()) - {f"/{n.name}" for n in nodes})
    if intruders:
        raise RuntimeError(f"{spec.name}: foreign nodes joined ROS domain {domain.env['ROS_DOMAIN_ID']} during the "
                           f"run ({', '.join(intruders)}): its numbers are not trustworthy")


def _spin_until(domain: PrivateDomain, parts, predicate, what: str) -> None:
    deadline = time.monotonic() + GRAPH_START_TIMEOUT
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {GRAPH_START_TIMEOUT:.0f} s waiting for {what}")
        _check_alive(parts, 0.0, "graph.log")
        domain.executor.spin_once(timeout_sec=0.05)


def _check_alive(parts, sim_time: float, log_name: str) -> None:
    for g in parts:
        if not g.alive():
            dead = [p.name for p in g.processes if p.returncode is not None]
            raise RuntimeError(f"node {', '.join(dead)} exited at sim time {sim_time:.1f} s (see {log_name})")


def _live_pids(parts) -> list[int]:
    return [p.pid for g in parts for p in g.processes if p.returncode is None]
