#!/usr/bin/env python3
"""Benchmark the simulator: headless World steps/s, and lockstep closed-loop ticks/s through ROS.

    .venv/bin/python scripts/bench_sim.py [--seconds 5] [--cpu 0] [--headless-only] [--json FILE [--quick]]

Headless: the World on every fidelity profile (sim_bridge/fidelity.py: ideal and car) side by side, in
interleaved one-second rounds so that the machine's load hits every profile alike.
    .venv/bin/python scripts/bench_sim.py --record [--rounds 5] [--recorder-cpu 1]   # without / with `qpicar record`

Closed loop: the sim node in lockstep mode and a trivial responder node that
answers each complete six-sonar set with one Twist (random left/forward/right),
either in one process on one executor, or as two processes (the sim node
started with `python -m sim_bridge.sim_node`, i.e. node_runner.spin, with its
`executor` parameter). Each with rclpy's SingleThreadedExecutor and with its
experimental EventsExecutor (C++ event queue, no wait-set rebuild per message).
Everything is pinned to one CPU (--cpu), DDS stays on localhost in a ROS domain
of its own.
"""
import argparse
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench_record import write_record  # noqa: E402

from qpicar_ros.ros.executors import make_executor  # noqa: E402
from qpicar_ros.ros.ros_env import isolated_env  # noqa: E402


def bench_headless(seconds: float, profile: str = "ideal") -> float:
    import numpy as np

    from sim_bridge.fidelity import fidelity_profile
    from sim_bridge.world import World, WorldConfig

    world = World(WorldConfig(fidelity=fidelity_profile(profile)), seed=0)
    rng = np.random.default_rng(0)
    twists = [world.car.action_twist(a) for a in range(3)]
    world.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in rng.integers(0, 3, size=1000):
            if world.step(*twists[a]).contact:
                world.reset()
        steps += 1000
    return steps / (time.perf_counter() - start)


def bench_headless_profiles(seconds: float) -> dict[str, float]:
    """Steps/s of every fidelity profile, `seconds` each, measured in interleaved rounds of about 1 s."""
    from sim_bridge.fidelity import PROFILES

    rounds = max(1, round(seconds))
    rates = {name: [] for name in PROFILES}
    for _ in range(rounds):
        for name in PROFILES:
            rates[name].append(bench_headless(seconds / rounds, name))
    return {name: sum(r) / len(r) for name, r in rates.items()}


def make_responder(context=None):
    import numpy as np
    from geometry_msgs.msg import Twist
    from rclpy.node import Node
    from sensor_msgs.msg import Range

    from qpicar_ros.core.car_model import CarModel
    from qpicar_ros.core.layout import CMD_VEL_TOPIC, SONARS
    from sim_bridge.sim_node import SENSOR_QOS

    class Responder(Node):
        """Answers every complete six-sonar set with one Twist."""

        def __init__(self, **kwargs):
            super().__init__("responder", **kwargs)
            self.pending = set()
            self.replies = 0
            self.rng = np.random.default_rng(0)
            self.twists = [CarModel().action_twist(a) for a in range(3)]
            self.pub = self.create_publisher(Twist, CMD_VEL_TOPIC, SENSOR_QOS)
            for s in SONARS:
                self.create_subscription(Range, s.topic, lambda m, n=s.name: self.on_range(n), SENSOR_QOS)

        def on_range(self, name):
            self.pending.add(name)
            if len(self.pending) == len(SONARS):
                self.pending.clear()
                msg = Twist()
                msg.linear.x, msg.angular.z = self.twists[int(self.rng.integers(0, 3))]
                self.pub.publish(msg)
                self.replies += 1

    return Responder(context=context) if context else Responder()


def spin_for(executor, seconds: float, counter, ready=None, cpu_seconds=None, measured: dict | None = None) -> float:
    """Spin `seconds` after the loop is running (and ready(), if given); return counter() increments per wall second.

    cpu_seconds(): CPU s used so far by the loop's processes; its increase per count goes to measured["cpu_us"]."""
    deadline = time.monotonic() + 10.0
    while counter() < 20 and time.monotonic() < deadline:  # discovery and the first timed-out ticks
        executor.spin_once(timeout_sec=0.05)
    deadline = time.monotonic() + READY_TIMEOUT
    while ready is not None and not ready():
        if time.monotonic() > deadline:
            raise RuntimeError(f"not ready after {READY_TIMEOUT:.0f} s of a running loop")
        executor.spin_once(timeout_sec=0.05)
    first, start, cpu = counter(), time.perf_counter(), cpu_seconds() if cpu_seconds else 0.0
    while time.perf_counter() - start < seconds:
        executor.spin_once(timeout_sec=0.05)
    count, elapsed = counter() - first, time.perf_counter() - start
    if cpu_seconds is not None and measured is not None:
        measured["cpu_us"] = 1e6 * (cpu_seconds() - cpu) / max(count, 1)
    return count / elapsed


READY_TIMEOUT = 30.0  # wall s for a recorder to subscribe to every topic of a running loop


EXECUTORS = ("single", "events")


def closed_loop_rate(seconds: float, kind: str, make_nodes, counter, ready=None, **cpu) -> float:
    """rclpy up, the nodes from make_nodes() on a `kind` executor, counter(nodes)'s rate, everything down.

    ready(nodes): measure only once it holds; cpu: spin_for's cpu_seconds and measured."""
    import rclpy

    rclpy.init()
    executor = make_executor(kind)
    nodes = make_nodes()
    for node in nodes:
        executor.add_node(node)
    try:
        return spin_for(executor, seconds, lambda: counter(nodes), ready and (lambda: ready(nodes)), **cpu)
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


# The closed loop measures the ROS plumbing per tick; what each profile's World costs is the headless line. On
# the ideal profile the figure compares with older trees, whose only World that was (scripts/bench_compare.sh).
CLOSED_LOOP_PROFILE = "ideal"


def bench_one_process(seconds: float, kind: str) -> float:
    from rclpy.parameter import Parameter

    from sim_bridge.sim_node import SimNode

    def make_nodes():
        lockstep = [Parameter("mode", value="lockstep"), Parameter("lockstep_timeout", value=0.2),
                    Parameter("profile", value=CLOSED_LOOP_PROFILE)]
        return [SimNode(parameter_overrides=lockstep), make_responder()]

    return closed_loop_rate(seconds, kind, make_nodes, lambda nodes: nodes[0].ticks)


def bench_two_processes(seconds: float, kind: str, ready=None, measured: dict | None = None) -> float:
    """ready(responder): measure once it holds; measured["cpu_us"]: CPU us per tick of the sim and the responder."""
    child = subprocess.Popen(  # node_runner.spin on the executor `kind` (the sim's `executor` parameter)
        [sys.executable, "-m", "sim_bridge.sim_node", "--ros-args", "-p", f"executor:={kind}",
         "-p", "mode:=lockstep", "-p", "lockstep_timeout:=0.2",
         "-p", f"profile:={CLOSED_LOOP_PROFILE}", "--log-level", "warn"],
        cwd=Path(__file__).resolve().parent.parent, env=os.environ.copy(),
    )
    try:
        return closed_loop_rate(seconds, kind, lambda: [make_responder()], lambda nodes: nodes[0].replies,
                                ready and (lambda nodes: ready(nodes[0])), measured=measured,
                                cpu_seconds=lambda: process_cpu_seconds(child.pid) + process_cpu_seconds(os.getpid()))
    finally:
        child.send_signal(signal.SIGINT)
        try:
            child.wait(timeout=10)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def process_cpu_seconds(pid: int) -> float:
    """User + system CPU time of a running process (/proc/<pid>/stat)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def recorder_subscribed(responder) -> bool:
    """Whether a recorder (the one other reader) subscribes to every topic of the loop: the sim's /clock, sonars and
    debug topics, the responder's cmd_vel. Measured before, the recording would cover part of the rounds only (it
    finds the sim's topics up to seconds after the responder's)."""
    from qpicar_ros.core.layout import CMD_VEL_TOPIC, CONTACT_TOPIC, ODOM_TOPIC, SONARS
    from sim_bridge.visualisation import MARKERS_TOPIC

    wanted = {"/clock": 1, CMD_VEL_TOPIC: 2, ODOM_TOPIC: 1, CONTACT_TOPIC: 1, MARKERS_TOPIC: 1}
    wanted.update({s.topic: 2 for s in SONARS})  # the responder and the recorder
    return all(responder.count_subscribers(topic) >= n for topic, n in wanted.items())


def bench_recording(seconds: float, rounds: int, recorder_cpu: int) -> list[tuple[float, float]]:
    """Alternating rounds of the two-process closed loop (sim | responder) without and with `qpicar record`.

    Two processes, as the training graph runs, not the one-process loop: there a reader in another process
    makes Fast DDS deliver faster (the loop ran up to 2x faster with any remote reader of one of its topics,
    measured here), which would hide the cost. The recorder records all topics as its own process, as a
    user runs it, pinned to `recorder_cpu` (-1: the loop's CPU, the worst case where they share one core); a
    round with it is measured only once it subscribes to every topic of the loop (recorder_subscribed).
    The rate with it pays for every message the sim now sends to one more process and for the debug topics
    (sim/odom, sim/contact, sim/markers) the sim only builds for a listener; the recorder's own CPU time is
    printed beside it, and so is the loop's (sim + responder, CPU us per tick: what the recording costs the
    loop, less sensitive than ticks/s to other work on the machine). Returns [(ticks/s without, ticks/s with,
    loop CPU us/tick without, with)] per round.
    """
    import tempfile

    root = Path(__file__).resolve().parent.parent
    pin = [] if recorder_cpu < 0 else ["taskset", "-c", str(recorder_cpu)]
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds):
            alone, recorded = {}, {}
            without = bench_two_processes(seconds, "single", measured=alone)
            out = Path(tmp, f"r{k}.mcap")
            recorder = subprocess.Popen([*pin, sys.executable, "-m", "qpicar_ros.cli", "record", "-o", str(out)],
                                        cwd=root, env=os.environ.copy(), stdout=subprocess.PIPE,
                                        stderr=subprocess.DEVNULL, text=True)
            try:
                time.sleep(3.0)  # the recorder's imports and start-up stay out of the measurement
                cpu_before = process_cpu_seconds(recorder.pid)
                with_recording = bench_two_processes(seconds, "single", recorder_subscribed, recorded)
                cpu = process_cpu_seconds(recorder.pid) - cpu_before
            finally:
                recorder.send_signal(signal.SIGINT)
                summary = recorder.communicate(timeout=30)[0].splitlines()
            messages = int(summary[0].split(": ")[1].split()[0])
            print(f"round {k + 1}: without {without:,.0f} ticks/s, recording all topics {with_recording:,.0f} "
                  f"ticks/s ({with_recording / without - 1:+.1%}); the loop's CPU {alone['cpu_us']:,.0f} -> "
                  f"{recorded['cpu_us']:,.0f} us/tick ({recorded['cpu_us'] / alone['cpu_us'] - 1:+.1%}); the recorder "
                  f"used {cpu:.2f} CPU s meanwhile and wrote {messages} messages, {out.stat().st_size / 1e6:.1f} MB",
                  flush=True)
            results.append((without, with_recording, alone["cpu_us"], recorded["cpu_us"]))
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="wall seconds per measurement")
    parser.add_argument("--cpu", type=int, default=0, help="pin to this CPU (-1: no pinning)")
    parser.add_argument("--headless-only", action="store_true", help="only the headless World, no ROS")
    parser.add_argument("--record", action="store_true", help="only: closed loop without / with recording")
    parser.add_argument("--rounds", type=int, default=5, help="--record: alternating rounds")
    parser.add_argument("--recorder-cpu", type=int, default=1, help="--record: pin the recorder here (-1: --cpu)")
    parser.add_argument("--json", type=Path, help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    os.environ.update(isolated_env())  # localhost only, a free ROS domain; inherited by the child process
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    print(f"cpu={args.cpu} ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} seconds={args.seconds}")
    if args.record:
        results = bench_recording(args.seconds, args.rounds, args.recorder_cpu)
        without, with_recording, cpu_without, cpu_recording = (statistics.median(r[i] for r in results)
                                                               for i in range(4))
        print(f"median of {len(results)} rounds: without {without:,.0f} ticks/s, recording {with_recording:,.0f} "
              f"ticks/s ({with_recording / without - 1:+.1%}); the loop's CPU {cpu_without:,.0f} -> "
              f"{cpu_recording:,.0f} us/tick ({cpu_recording / cpu_without - 1:+.1%})")
        write_record(args.json, "sim_record", {
            "seconds": args.seconds, "rounds": len(results), "recorder_cpu": args.recorder_cpu,
            "rounds_ticks_per_s": [{"without": w, "recording": r} for w, r, _, _ in results],
            "median_without_ticks_per_s": without, "median_recording_ticks_per_s": with_recording,
            "rounds_loop_cpu_us_per_tick": [{"without": w, "recording": r} for _, _, w, r in results],
            "median_without_loop_cpu_us_per_tick": cpu_without,
            "median_recording_loop_cpu_us_per_tick": cpu_recording}, args.quick)
        return
    rates = bench_headless_profiles(args.seconds)
    for name, rate in rates.items():
        print(f"headless World steps/s, {name} profile (six 5-ray cones, random actions): {rate:,.0f} "
              f"({rate / rates['ideal']:.2f} x ideal)", flush=True)
    loops = {}
    for kind in () if args.headless_only else EXECUTORS:
        one = bench_one_process(args.seconds, kind)
        print(f"lockstep closed loop, {kind} executor, one process (sim + responder): {one:,.0f} ticks/s", flush=True)
        two = bench_two_processes(args.seconds, kind)
        print(f"lockstep closed loop, {kind} executor, two processes (sim | responder): {two:,.0f} ticks/s", flush=True)
        loops[kind] = {"one_process": one, "two_processes": two}
    write_record(args.json, "sim", {"seconds": args.seconds, "headless_steps_per_s": rates,
                                    "closed_loop_ticks_per_s": loops}, args.quick)


if __name__ == "__main__":
    main()
