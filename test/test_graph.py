"""The whole graph in one executor: sim (lockstep) + discretiser + recovery + agent.

The agent drives, episodes end in crashes, recovery reverses the car, the next episode starts,
and the checkpoint and crash log are written; all in simulated time.
"""
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Bool, Float64MultiArray

from qpicar_ros.core.crashlog import read_crash_log
from qpicar_ros.learning import checkpoint
from qpicar_ros.nodes.agent_node import AgentNode
from qpicar_ros.nodes.discretiser_node import DiscretiserNode
from qpicar_ros.nodes.recovery_node import RecoveryNode
from qpicar_ros.ros.messages import CrashEvent, Progress, decode_record
from qpicar_ros.ros.ros_wiring import LATCHED
from sim_bridge.sim_node import SimNode


def params(**values):
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.parametrize("algorithm, agent_input", [("qlearning", "levels"), ("dqn", "levels"), ("dqn", "ranges")])
def test_agent_drives_crashes_recovers_and_restarts(ros_context, executor, spin_until, tmp_path, algorithm,
                                                    agent_input):
    ckpt = tmp_path / ("agent.npz" if algorithm == "qlearning" else "agent.pt")
    log = tmp_path / "crash_log.csv"
    sim_time = params(use_sim_time=True)
    agent = AgentNode(context=ros_context, parameter_overrides=sim_time + params(
        algorithm=algorithm, input=agent_input, checkpoint=str(ckpt), autosave_every=1, seed=1))
    nodes = [
        SimNode(context=ros_context, parameter_overrides=params(mode="lockstep", lockstep_timeout=1.0, seed=1)),
        DiscretiserNode(context=ros_context, parameter_overrides=sim_time),
        RecoveryNode(context=ros_context, parameter_overrides=sim_time + params(crash_log=str(log), seed=1)),
        agent,
    ]
    watcher = Node("watcher", context=ros_context)
    crashes, progress, active = [], [], []
    watcher.create_subscription(Float64MultiArray, "crash", lambda m: crashes.append(decode_record(CrashEvent, m)),
                                10)
    watcher.create_subscription(Float64MultiArray, "agent/progress",
                                lambda m: progress.append(decode_record(Progress, m)), 10)
    watcher.create_subscription(Bool, "recovery/active", lambda m: active.append(m.data), LATCHED)
    for node in [*nodes, watcher]:
        executor.add_node(node)

    assert spin_until(lambda: agent.core.episode >= 3 and len(crashes) >= 3, timeout=60.0), (
        f"episodes {agent.core.episode}, crashes {len(crashes)}")
    sim = nodes[0]
    # The agent drove: it learned transitions, and the sim advanced in lockstep with the commands.
    assert agent.core.steps > 10 and sim.ticks > agent.core.steps
    # Recovery ran between episodes (true then false, each crash) and the agent restarted after it.
    assert spin_until(lambda: active.count(True) >= 3 and active.count(False) >= 3)
    assert agent.core.dropped_states > 0
    assert progress and [p.episode for p in progress] == list(range(1, len(progress) + 1))
    assert all(p.duration > 0 for p in progress)
    # Durations are simulated seconds, agreeing with recovery's own episode bookkeeping within a few ticks.
    assert abs(progress[1].duration - crashes[1].duration) < 0.5
    assert len(read_crash_log(log)) >= 3
    meta, _ = checkpoint.load(ckpt)
    assert meta["algorithm"] == algorithm and meta["episode"] >= 1
    assert agent.bad_messages == 0 and agent.misaligned_states == 0
