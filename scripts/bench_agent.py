#!/usr/bin/env python3
"""Decision latency of the agent (state in -> Twist out) for each algorithm, measured in one run.

For every algorithm the script measures, over N states (a crash every 40th, silent):
  core     AgentCore.act alone and the learning step after it (no ROS), per state;
  node     inside the agent node: state callback entered -> Twist published (what /diagnostics reports);
  ros      round trip through DDS in one process: a driver publishes `state` and waits for `cmd_vel`.
Usage: .venv/bin/python scripts/bench_agent.py [--states 3000] [--json FILE [--quick]]
"""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
from bench_record import write_record  # noqa: E402

from qpicar_ros.ros.ros_env import claim_domain_id, localhost_only  # noqa: E402

CONFIGS = {
    "qlearning": {"algorithm": "qlearning"},
    "dqn-thesis": {"algorithm": "dqn", "dqn_mode": "thesis"},
    "dqn-modern": {"algorithm": "dqn", "dqn_mode": "modern"},
}


def states(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    for i in range(n):
        crash = i % 40 == 39
        levels = tuple(int(x) for x in rng.integers(0, 3, size=5))
        yield (levels[0], -1, *levels[2:]) if crash else levels, crash


def quantiles_ms(samples) -> dict:
    a = np.asarray(samples) * 1e3
    return {"median_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)), "n": len(a)}


def ms(samples) -> str:
    q = quantiles_ms(samples)
    return f"median {q['median_ms']:.3f} ms, p99 {q['p99_ms']:.3f} ms"


def bench_core(overrides: dict, n: int) -> tuple[list, list]:
    from qpicar_ros.learning.agent import AgentConfig, AgentCore

    core = AgentCore(AgentConfig(**overrides))
    act, learn = [], []
    for i, (levels, crash) in enumerate(states(n)):
        t0 = time.perf_counter()
        action = core.act(levels, crash, now=i * 0.1)
        t1 = time.perf_counter()
        core.learn_pending()
        t2 = time.perf_counter()
        if action is not None:
            act.append(t1 - t0)
            learn.append(t2 - t1)
    return act, learn


def bench_ros(overrides: dict, n: int, tmp: str) -> tuple[list, list]:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    agent, driver, received, pub, end_pub = _agent_and_driver(context, executor, overrides, tmp)
    round_trips = _round_trips(executor, agent, received, pub, end_pub, n)
    in_node = list(agent.latencies)
    agent._destroyed = True  # a benchmark run: no checkpoint
    for node in (agent, driver):
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    context.try_shutdown()
    return in_node, round_trips


def _agent_and_driver(context, executor, overrides: dict, tmp: str):
    """The agent node and a driver node (state and recovery/end out, cmd_vel arrival times in), matched."""
    from geometry_msgs.msg import Twist
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from std_msgs.msg import Float64MultiArray, Int32MultiArray

    from qpicar_ros.nodes.agent_node import AgentNode

    params = [Parameter(k, value=v) for k, v in overrides.items()]
    # One file per learner: each agent node holds its checkpoint's lock until the process ends.
    name = "_".join(str(overrides[k]) for k in ("algorithm", "dqn_mode") if k in overrides)
    params.append(Parameter("checkpoint", value=os.path.join(tmp, f"bench_{name}")))
    params.append(Parameter("autosave_every", value=0))
    agent = AgentNode(context=context, parameter_overrides=params)
    driver = Node("bench_driver", context=context)
    received = []
    driver.create_subscription(Twist, "cmd_vel", lambda m: received.append(time.perf_counter()), 10)
    pub = driver.create_publisher(Int32MultiArray, "state", 10)
    end_pub = driver.create_publisher(Float64MultiArray, "recovery/end", 10)
    executor.add_node(agent)
    executor.add_node(driver)
    while not (pub.get_subscription_count() and end_pub.get_subscription_count()
               and driver.count_publishers("cmd_vel")):
        executor.spin_once(timeout_sec=0.01)
    return agent, driver, received, pub, end_pub


def _round_trips(executor, agent, received: list, pub, end_pub, n: int) -> list:
    """Publish n states; the seconds from each driving state to its Twist (crash states: recovery hands back)."""
    from qpicar_ros.ros.messages import RecoveryEnd, StateRecord, encode_record, encode_state

    round_trips = []
    for i, (levels, crash) in enumerate(states(n)):
        before = len(received)
        t0 = time.perf_counter()
        pub.publish(encode_state(StateRecord(levels, crash, i // 10, (i % 10) * 100_000_000)))
        if crash:  # silent; recovery (played here) hands the ticks back at once
            sec, nanosec = i // 10, (i % 10) * 100_000_000
            end_pub.publish(encode_record(RecoveryEnd(agent.core.episode + 1, sec, nanosec)))
            while agent.gate.recovering or agent.gate.answered_until_ns is None:
                executor.spin_once(timeout_sec=0.01)
            continue
        deadline = t0 + 2.0
        while len(received) == before and time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if len(received) > before:
            round_trips.append(received[-1] - t0)
    return round_trips


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--states", type=int, default=3000)
    parser.add_argument("--json", help="also write the numbers, command, date, machine and commit here")
    parser.add_argument("--quick", action="store_true", help="--json: mark the record as a shortened run")
    args = parser.parse_args()
    numbers = {"states": args.states, "algorithms": {}}
    localhost_only()
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in CONFIGS.items():
            act, learn = bench_core(overrides, args.states)
            in_node, round_trips = bench_ros(overrides, args.states, tmp)
            print(f"{name}:")
            print(f"  core act          {ms(act)}   (n={len(act)})")
            print(f"  core learn step   {ms(learn)}   (after the command is out)")
            print(f"  node state->Twist {ms(in_node)}   (last {len(in_node)} states)")
            print(f"  ros round trip    {ms(round_trips)}   (n={len(round_trips)}, driver publish -> cmd_vel received)")
            numbers["algorithms"][name] = {"core_act": quantiles_ms(act), "core_learn": quantiles_ms(learn),
                                           "node_state_to_twist": quantiles_ms(in_node),
                                           "ros_round_trip": quantiles_ms(round_trips)}
    write_record(args.json, "agent", numbers, args.quick)


if __name__ == "__main__":
    main()
