#!/usr/bin/env python3
"""What recording every topic costs the full training graph: its ticks/s without and with the recorder node.

    .venv/bin/python scripts/bench_graph_record.py [--rounds 20] [--seconds 6] [--algorithm qlearning]
        [--reliability match best_effort] [--recorder-cpu -1] [--json FILE]

One run of the sim graph (sim, discretiser, recovery, agent: `qpicar launch sim`, each node its own process,
lockstep, learning) in a ROS domain of its own. While it trains, windows without and with the recorder
alternate: the recorder node (what `record:=true` adds; every topic) is started, measured once it subscribes to
every topic of the graph, and stopped with Ctrl-C before the next window. Each round holds a window without it
and one with it at each --reliability (its parameter), in an order that turns each round. Side by side in one run,
a slow drift of the machine's speed hits both alike, which separate runs of the graph would not ensure (their
rates ranged 215-323 ticks/s over 28 launches here). With --recorder-cpu N the recorder (and the bench's own node)
run on CPU N and the graph on the others, both arms alike: what recording costs where the recorder has a core the
graph does not use, i.e. the graph's own share of the cost (its writers delivering to one more reader). Ticks
come from the sim's /diagnostics (its tick count, once a wall second); CPU from /proc, per process. Each
recording is checked for loss: the sim's per-tick topics hold as many messages as each other over the span where
all of them are subscribed.
"""
import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_record import write_record  # noqa: E402
from bench_sim import process_cpu_seconds  # noqa: E402

from qpicar_ros.core.layout import SONAR_SET_TOPIC, SONARS  # noqa: E402
from qpicar_ros.core.node_params import RELIABILITIES  # noqa: E402
from qpicar_ros.ros import launcher, ros_env  # noqa: E402
from qpicar_ros.ros.topic_probe import spin_for  # noqa: E402
from sim_bridge.reports.readme_bench import RECORDING_TARGET, graph_cpu  # noqa: E402
from sim_bridge.reports.stats import bootstrap_ci  # noqa: E402

# The sim's own: one message a tick each (cmd_vel is not: a tick the commander missed advances on a timeout).
PER_TICK_TOPICS = ["/clock", *(f"/{s.topic}" for s in SONARS), f"/{SONAR_SET_TOPIC}", "/sim/odom", "/sim/contact"]
SETTLE_S = 1.0  # wall s after the recorder subscribed / exited, before a window starts


class Observer:
    """The bench's own node: the sim's tick count from /diagnostics, and who subscribes to the graph's topics."""

    def __init__(self):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bench_graph_record", context=self.context)
        self.ticks: list[tuple[float, int]] = []  # (monotonic s, sim ticks)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == "sim: world":
                self.ticks.append((time.monotonic(), int({v.key: v.value for v in status.values}["ticks"])))

    def spin_for(self, seconds: float, until=None) -> bool:
        return spin_for(self.executor, seconds, until)

    def recorded_by(self, name: str) -> bool:
        """Whether node `name` subscribes to every topic that has a publisher other than it (the whole graph)."""
        for topic, _ in self.node.get_topic_names_and_types():
            publishers = {i.node_name for i in self.node.get_publishers_info_by_topic(topic)} - {name}
            if publishers - {self.node.get_name()} and name not in {
                    i.node_name for i in self.node.get_subscriptions_info_by_topic(topic)}:
                return False
        return True

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def window(observer: Observer, seconds: float, pids: dict[str, int]) -> dict:
    """Ticks/s and CPU us per tick of each process over `seconds` (between the first and last tick counts)."""
    observer.ticks.clear()
    observer.spin_for(seconds + 1.0, until=lambda: observer.ticks)
    cpu_before = {name: process_cpu_seconds(pid) for name, pid in pids.items()}
    (t0, n0) = observer.ticks[-1]
    observer.spin_for(seconds)
    (t1, n1) = observer.ticks[-1]
    cpu = {name: process_cpu_seconds(pid) - cpu_before[name] for name, pid in pids.items()}
    return {"ticks_per_s": (n1 - n0) / (t1 - t0), "cpu_us_per_tick": {k: v / (n1 - n0) * 1e6 for k, v in cpu.items()}}


def lost_ticks(path: Path) -> int:
    """Ticks missing from the recording: per-tick topics hold a message for every tick (by /clock) once all of them
    are subscribed (the recorder subscribes one after another), up to the last one or two in flight at the stop."""
    from mcap.reader import make_reader

    log_times: dict[str, list[int]] = {t: [] for t in PER_TICK_TOPICS}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=PER_TICK_TOPICS):
            log_times[channel.topic].append(message.log_time)
    start = max(times[0] for times in log_times.values())
    end = min(times[-1] for times in log_times.values())
    counts = [sum(start <= t <= end for t in times) for times in log_times.values()]
    return max(0, max(counts) - min(counts) - 1)


def recording_counts(path: Path) -> dict[str, int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}


def recorded_window(observer: Observer, seconds: float, pids: dict[str, int], out: Path, env: dict,
                    reliability: str) -> dict:
    """One window with the recorder node running (started before, stopped after it); its recording checked."""
    recorder = subprocess.Popen([sys.executable, "-m", "qpicar_ros.recording.recorder_node", "--ros-args", "-p",
                                 f"output:={out}", "-p", f"reliability:={reliability}"],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        if not observer.spin_for(30.0, until=lambda: observer.recorded_by("recorder")):
            raise RuntimeError("the recorder did not subscribe to every topic within 30 s")
        observer.spin_for(SETTLE_S)  # its start-up work stays out of the window
        measured = window(observer, seconds, {**pids, "recorder": recorder.pid})
    finally:
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
    counts = recording_counts(out)
    measured.update(messages=sum(counts.values()), topics=len(counts), bytes=out.stat().st_size,
                    lost=lost_ticks(out))
    return measured


def bench(rounds: int, seconds: float, algorithm: str, reliabilities: list[str], pinning=None) -> list[dict]:
    """pinning: None, or (the graph's CPUs, the recorder's CPU)."""
    data = Path(tempfile.mkdtemp(prefix="qpicar_bench_record_"))
    env = ros_env.isolated_env(dict(os.environ, QPICAR_DATA_DIR=str(data)))
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]  # the observer's domain is the graph's
    overrides = {"agent": {"algorithm": algorithm, "checkpoint": str(data / "agent.ckpt")},
                 "recovery": {"crash_log": str(data / "crash_log.csv")}}
    if pinning:  # children inherit the affinity of the thread that starts them, threads too
        os.sched_setaffinity(0, pinning[0])
    graph = launcher.launch_graph("sim", overrides, env=env, output=None)
    if pinning:
        os.sched_setaffinity(0, {pinning[1]})  # the observer's threads and each recorder
    observer = Observer()
    try:
        pids = {p.name: p.pid for p in graph.processes}
        observer.spin_for(10.0)  # start-up (imports, the first episodes) out of the measurement
        results = []
        for k in range(rounds):
            arms = [None, *reliabilities]
            arms = arms[k % len(arms):] + arms[:k % len(arms)]  # each arm first, second, ... as often
            result = {}
            for arm in arms:
                if arm is None:
                    result["without"] = window(observer, seconds, pids)
                else:
                    result[arm] = recorded_window(observer, seconds, pids, data / f"round{k}_{arm}.mcap", env, arm)
                observer.spin_for(SETTLE_S)  # a recorder's exit stays out of the next window
            if not graph.alive():
                raise RuntimeError(f"the graph stopped: {graph.returncodes()}")
            results.append(result)
            print(f"round {k + 1}: without {result['without']['ticks_per_s']:,.0f} ticks/s, graph CPU "
                  f"{graph_cpu(result['without']):,.0f} us/tick", flush=True)
            for arm in reliabilities:
                r = result[arm]
                print(f"  recording every topic, {arm}: {r['ticks_per_s']:,.0f} ticks/s "
                      f"({change(result, arm):+.1%}); graph CPU {graph_cpu(r):,.0f} us/tick, the recorder's "
                      f"{r['cpu_us_per_tick']['recorder']:,.0f}; {r['messages']} messages on {r['topics']} topics, "
                      f"ticks lost {r['lost']}", flush=True)
        return results
    finally:
        graph.stop(timeout=20.0)
        observer.close()
        shutil.rmtree(data, ignore_errors=True)


def change(result: dict, arm: str) -> float:
    return result[arm]["ticks_per_s"] / result["without"]["ticks_per_s"] - 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=20,
                        help="rounds: a window without the recorder and one per --reliability")
    parser.add_argument("--seconds", type=float, default=6.0, help="wall s of each window")
    parser.add_argument("--algorithm", default="qlearning", choices=["qlearning", "dqn"])
    parser.add_argument("--reliability", nargs="+", default=list(RELIABILITIES), choices=RELIABILITIES,
                        help="the recorder's reliability parameter: one window each a round")
    parser.add_argument("--recorder-cpu", type=int, default=-1,
                        help="the recorder and the bench's node on this CPU, the graph on the others (-1: unpinned)")
    parser.add_argument("--json", type=Path, help="write the numbers and run info here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    cpus = os.sched_getaffinity(0)
    if args.recorder_cpu >= 0 and (args.recorder_cpu not in cpus or len(cpus) < 2):
        parser.error(f"--recorder-cpu {args.recorder_cpu}: needs that CPU and another of {sorted(cpus)}")
    graph_cpus = cpus - {args.recorder_cpu}
    results = bench(args.rounds, args.seconds, args.algorithm, args.reliability,
                    (graph_cpus, args.recorder_cpu) if args.recorder_cpu >= 0 else None)
    median = {arm: statistics.median(r[arm]["ticks_per_s"] for r in results) for arm in ["without", *args.reliability]}
    changes = {}
    print(f"{len(results)} rounds: median without {median['without']:,.0f} ticks/s")
    for arm in args.reliability:
        ratios = [change(r, arm) for r in results]
        low, high = bootstrap_ci(ratios)
        changes[arm] = {"mean": statistics.mean(ratios), "ci": [low, high]}
        print(f"  recording, {arm}: median {median[arm]:,.0f} ticks/s; change per round: mean "
              f"{statistics.mean(ratios):+.1%} (95% CI {low:+.1%} to {high:+.1%}; retired target >= "
              f"{RECORDING_TARGET:.0%})")
    name = "graph_record" if args.recorder_cpu < 0 else "graph_record_own_cpu"  # as docs/bench names them
    write_record(args.json, name, {
        "algorithm": args.algorithm, "seconds": args.seconds, "reliabilities": args.reliability,
        "recorder_cpu": args.recorder_cpu, "graph_cpus": sorted(graph_cpus), "rounds": results,
        "median_ticks_per_s": median, "change": changes,
        "ticks_lost": {arm: sum(r[arm]["lost"] for r in results) for arm in args.reliability}}, args.quick)


if __name__ == "__main__":
    main()
