"""Fault injection into the control tick's nodes on one in-process executor (issue 13, holes 1-5, 9-11).

msg_notes/faults.md, "Stamps, silence and two graphs": every case asserts the safe outcome (the node lives, the
car gets a zero command or keeps a correct state, a diagnostic names the fault, no crash row is lost).
"""
import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range
from sonar_rig import CLEAR, SIM_TIME, SonarRig, to_time
from std_msgs.msg import Int32MultiArray

from qpicar_ros.core.crashlog import read_crash_log
from qpicar_ros.core.file_lock import FileInUseError
from qpicar_ros.core.layout import (
    CMD_VEL_TOPIC,
    CRASH_TOPIC,
    SONAR_BY_NAME,
    SONAR_MAX_RANGE,
    SONAR_MIN_RANGE,
    STATE_TOPIC,
)
from qpicar_ros.core.sonar_input import SonarInput
from qpicar_ros.nodes.agent_node import AgentNode
from qpicar_ros.nodes.discretiser_node import DiscretiserNode
from qpicar_ros.nodes.recovery_node import RecoveryNode
from qpicar_ros.ros.ros_wiring import sonar_statuses
from sim_bridge.sim_node import SimNode

PERIOD = 0.1
CRASHED = {**CLEAR, "front": 0.05}


def reading(rig, name, value, stamp: float, frame_id=None, radiation_type=Range.ULTRASOUND):
    msg = Range(radiation_type=radiation_type, field_of_view=0.52, min_range=SONAR_MIN_RANGE,
                max_range=SONAR_MAX_RANGE, range=float(value))
    msg.header.stamp = to_time(stamp)
    msg.header.frame_id = SONAR_BY_NAME[name].frame_id if frame_id is None else frame_id
    rig.range_pubs[name].publish(msg)


@pytest.fixture
def graph(ros_context, executor, spin_until, tmp_path):
    """discretiser + recovery + a rig playing the car, all on sim time."""
    disc = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    rec = RecoveryNode(context=ros_context, parameter_overrides=SIM_TIME + [
        Parameter("crash_log", value=str(tmp_path / "crash_log.csv"))])
    rig = SonarRig(ros_context)
    for node in (disc, rec, rig):
        executor.add_node(node)
    assert spin_until(lambda: rig.connected(STATE_TOPIC, CRASH_TOPIC, CMD_VEL_TOPIC)
                      and all(p.get_subscription_count() >= 1 for p in rig.range_pubs.values())
                      and rig.range_pubs["front"].get_subscription_count() == 2)
    return disc, rec, rig


def tick(rig, spin_until, disc, t, ranges=CLEAR, stamp=None):
    """One tick at clock t (sonars stamped `stamp`, default t); wait for its state."""
    before = disc.states_published
    rig.publish_clock(t)
    assert spin_until(lambda: abs(disc._now() - t) < 1e-6)
    rig.publish_ranges(t if stamp is None else stamp, ranges)
    assert spin_until(lambda: disc.states_published > before), f"no state at t={t}"


def status(node, name_part):
    statuses = sonar_statuses(node, node.input, node._now())
    return next(s for s in statuses if name_part in s.name)


def test_a_future_stamped_reading_is_refused_and_states_and_crashes_go_on(graph, spin_until):  # hole 1
    disc, rec, rig = graph
    t = 5.0
    tick(rig, spin_until, disc, t)
    reading(rig, "front", 0.5, t + 1e6)  # one reading stamped now + 10^6 s
    assert spin_until(lambda: disc.input.health["front"].bad_stamps == 1 and rec.input.health["front"].bad_stamps == 1)
    for _ in range(3):
        t += PERIOD
        tick(rig, spin_until, disc, t)
    t += PERIOD
    tick(rig, spin_until, disc, t, CRASHED)  # crash detection works: recovery logs the crash and stops the car
    assert spin_until(lambda: len(rig.crashes) == 1 and rig.cmds)
    assert rig.cmds[0].linear.x == 0.0 and rig.cmds[0].angular.z == 0.0  # the stop, on the crash tick
    for node in (disc, rec):
        s = status(node, "sonar/front")
        assert s.level == DiagnosticStatus.WARN and "stamped more than 5 s from the clock" in s.message
        assert {kv.key: kv.value for kv in s.values}["bad_stamps"] == "1"


def test_health_counts_only_what_the_set_uses():  # hole 1: a late reading is not a valid one
    sonar_input = SonarInput(("front",), ("front",), stale_timeout=0.5)
    sonar_input.reading("front", 1.0, SONAR_MIN_RANGE, SONAR_MAX_RANGE, 2_000_000_000, 2.0)
    assert not sonar_input.reading("front", 1.0, SONAR_MIN_RANGE, SONAR_MAX_RANGE, 1_900_000_000, 2.1)
    health = sonar_input.health["front"]
    assert (health.valid, health.late, health.last_valid_time) == (1, 1, 2.0)
    assert sonar_input.stale(2.6) == ("front",)  # only late readings: stale, so the discretiser stops the car


def test_a_persistently_bad_stamp_makes_the_sonar_stale_and_the_car_stop(graph, spin_until):  # hole 1
    disc, rec, rig = graph
    t = 5.0
    tick(rig, spin_until, disc, t)
    stops = len(rig.cmds)
    while t < 6.0:  # the front is stamped in the future from now on
        t += PERIOD
        rig.publish_clock(t)
        assert spin_until(lambda t=t: abs(disc._now() - t) < 1e-6)
        rig.publish_ranges(t, {k: v for k, v in CLEAR.items() if k != "front"})
        reading(rig, "front", 1.0, t + 1e6)
    assert spin_until(lambda: disc.stale_stops > 0 and len(rig.cmds) > stops)
    assert rig.cmds[-1].linear.x == 0.0


def test_unstamped_readings_are_dated_on_receipt_and_states_and_stop_work(graph, spin_until):  # hole 2
    disc, rec, rig = graph
    t = 5.0
    for _ in range(3):
        t += PERIOD
        tick(rig, spin_until, disc, t, stamp=0.0)
    t += PERIOD
    tick(rig, spin_until, disc, t, CRASHED, stamp=0.0)
    assert spin_until(lambda: len(rig.crashes) == 1 and rig.cmds)
    assert rig.cmds[0].linear.x == 0.0
    s = status(disc, "sonar/front")
    assert s.level == DiagnosticStatus.WARN and "unstamped" in s.message
    assert status(rec, "sonar/rear").level == DiagnosticStatus.WARN


@pytest.mark.parametrize("frame_id, radiation_type", [("base_link", Range.ULTRASOUND),
                                                      (None, Range.INFRARED)])
def test_a_foreign_reading_is_refused_and_named(graph, spin_until, frame_id, radiation_type):  # hole 5
    disc, rec, rig = graph
    t = 5.0
    tick(rig, spin_until, disc, t)
    t += PERIOD
    rig.publish_clock(t)
    assert spin_until(lambda: abs(disc._now() - t) < 1e-6)
    reading(rig, "front", 0.10, t, frame_id=frame_id, radiation_type=radiation_type)  # would be a crash
    assert spin_until(lambda: disc.input.health["front"].refused == 1 and rec.input.health["front"].refused == 1)
    tick(rig, spin_until, disc, t, {k: v for k, v in CLEAR.items() if k != "front"} | {"front": 1.0})
    assert rig.crashes == [] and not disc.tick.take(t)
    s = status(disc, "sonar/front")
    assert s.level == DiagnosticStatus.WARN and "refused" in s.message
    assert (frame_id or "sonar_front_link") in s.message and f"radiation type {radiation_type}" in s.message


def test_a_sonar_stuck_at_no_echo_is_flagged_and_still_used():  # hole 5
    sonar_input = SonarInput(("front",), ("front",), stale_timeout=0.5, no_echo_timeout=30.0)
    t = 1.0
    while t < 32.0:
        assert sonar_input.reading("front", math.inf, SONAR_MIN_RANGE, SONAR_MAX_RANGE, round(t * 1e9), t)
        t += 0.5
    level, message = sonar_input.condition("front", t, stale=False)
    assert level == "warn" and "stuck at no echo" in message
    sonar_input.reading("front", 1.0, SONAR_MIN_RANGE, SONAR_MAX_RANGE, round(t * 1e9), t)
    assert sonar_input.condition("front", t, stale=False) == ("ok", "ok")


def test_recovery_diagnostics_report_pending_rows_and_failures(graph, spin_until, tmp_path):  # hole 9
    disc, rec, rig = graph
    log = tmp_path / "crash_log.csv"
    assert rec.crash_log_status().level == DiagnosticStatus.OK
    # The recovery node publishes /diagnostics (wall timer): the crash log, its sonars, its inputs.
    assert spin_until(lambda: any(s.name == "recovery: crash log" for a in rig.diagnostics for s in a.status))
    names = {s.name for a in rig.diagnostics for s in a.status if s.name.startswith("recovery")}
    assert {"recovery: crash log", "recovery: sonar/front", "recovery: sonar/rear", "recovery: inputs"} <= names
    t = 5.0
    tick(rig, spin_until, disc, t)
    saved = log.read_bytes()
    log.unlink()
    log.mkdir()  # the next append fails: a directory where the log should be
    t += PERIOD
    tick(rig, spin_until, disc, t, CRASHED)
    assert spin_until(lambda: len(rig.crashes) == 1)
    s = rec.crash_log_status()
    assert s.level == DiagnosticStatus.ERROR and "1 crash-log row(s) not on disk" in s.message
    log.rmdir()
    log.write_bytes(saved)
    rec.writer.flush()
    s = rec.crash_log_status()
    assert s.level == DiagnosticStatus.WARN and {kv.key: kv.value for kv in s.values}["pending_rows"] == "0"
    assert len(read_crash_log(log)) == 1  # the kept row reached the file


def test_a_recovery_node_gone_mid_recovery_stops_the_car(ros_context, executor, spin_until, tmp_path):  # hole 4
    disc = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    rec = RecoveryNode(context=ros_context, parameter_overrides=SIM_TIME + [
        Parameter("crash_log", value=str(tmp_path / "crash_log.csv"))])
    agent = AgentNode(context=ros_context, parameter_overrides=SIM_TIME + [
        Parameter("checkpoint", value=str(tmp_path / "agent.npz"))])
    rig = SonarRig(ros_context)
    for node in (disc, rec, agent, rig):
        executor.add_node(node)
    assert spin_until(lambda: rig.connected(STATE_TOPIC, CRASH_TOPIC, CMD_VEL_TOPIC)
                      and agent.count_publishers(STATE_TOPIC) == 1
                      and rig.range_pubs["front"].get_subscription_count() == 2)
    t = 5.0
    tick(rig, spin_until, disc, t)
    t += PERIOD
    tick(rig, spin_until, disc, t, CRASHED)
    assert spin_until(lambda: agent.gate.recovering and agent.gate.confirmed)
    executor.remove_node(rec)
    rec.destroy_node()  # the recovery node is gone mid-recovery: recovery/active=true stays latched
    gone = time.monotonic()
    cmds = len(rig.cmds)
    assert spin_until(lambda: agent.gate.recovery_silent and len(rig.cmds) > cmds)
    elapsed = time.monotonic() - gone
    print(f"recovery gone -> zero command after {elapsed:.3f} s")
    assert rig.cmds[-1].linear.x == 0.0 and rig.cmds[-1].angular.z == 0.0
    learning = agent.diagnostic_statuses()[0]
    assert learning.level == DiagnosticStatus.ERROR and "recovery silent" in learning.message
    assert agent.gate.recoveries_lost == 1
    # A restarted recovery node says recovery/active=false; the gate drives again after its grace count.
    rec2 = RecoveryNode(context=ros_context, parameter_overrides=SIM_TIME + [
        Parameter("crash_log", value=str(tmp_path / "crash_log.csv"))])
    executor.add_node(rec2)
    assert spin_until(lambda: not agent.gate.recovery_silent)
    assert len(read_crash_log(tmp_path / "crash_log.csv")) == 1  # the crash row survived the kill


def test_a_second_graph_on_the_same_crash_log_or_checkpoint_refuses_to_start(ros_context, tmp_path):  # hole 10
    log = str(tmp_path / "crash_log.csv")
    first = RecoveryNode(context=ros_context, parameter_overrides=[Parameter("crash_log", value=log)])
    with pytest.raises(FileInUseError, match=rf"{log}: in use by another graph \(recovery pid \d+, ROS_DOMAIN_ID"):
        RecoveryNode(context=ros_context, parameter_overrides=[Parameter("crash_log", value=log)])
    ckpt = str(tmp_path / "agent.npz")
    agent = AgentNode(context=ros_context, parameter_overrides=[Parameter("checkpoint", value=ckpt)])
    with pytest.raises(FileInUseError, match=rf"{ckpt}: in use by another graph \(agent pid"):
        AgentNode(context=ros_context, parameter_overrides=[Parameter("checkpoint", value=ckpt)])
    first.destroy_node()
    agent.destroy_node()
    RecoveryNode(context=ros_context, parameter_overrides=[Parameter("crash_log", value=log)]).destroy_node()


def test_two_sims_in_one_domain_are_reported(ros_context, executor, spin_until):  # hole 11
    sims = [SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep"),
                                                              Parameter("lockstep_timeout", value=30.0)])
            for _ in range(2)]
    disc = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    watcher = Node("watcher", context=ros_context)
    watcher.create_subscription(Int32MultiArray, STATE_TOPIC, lambda m: None, 10)
    for node in (*sims, disc, watcher):
        executor.add_node(node)
    assert spin_until(lambda: disc.count_publishers("sonar/front") == 2 and sims[0].count_publishers("/clock") == 2)
    from qpicar_ros.ros.ros_wiring import publishers_status
    s = publishers_status(sims[0], ["/clock"])
    assert s.level == DiagnosticStatus.ERROR and "/clock has 2 publishers" in s.message
    s = publishers_status(disc, ["sonar/front"])
    assert s.level == DiagnosticStatus.ERROR and "sonar/front has 2 publishers" in s.message
    # The safe action: no state from the mixed readings, and the car stopped, within one check period.
    stops = []
    watcher.create_subscription(Twist, CMD_VEL_TOPIC, stops.append, 10)
    assert spin_until(lambda: "sonar/front" in disc.crosstalk and stops)
    published = disc.states_published
    assert all(m.linear.x == 0.0 and m.angular.z == 0.0 for m in stops)
    for sim in sims:  # more readings from both sims: still no state
        sim.publish(sim.world.step(0.0, 0.0))
    assert spin_until(lambda: len(stops) >= 2) and disc.states_published == published


def test_a_recovery_that_never_ends_is_silent_after_its_timeout():  # hole 4, a kill -9 DDS has not noticed yet
    from qpicar_ros.core.recovery_gate import RecoveryGate
    gate = RecoveryGate(silence_ns=8_000_000_000)
    gate.on_crash_state()
    gate.on_active(True)
    t = 10_000_000_000
    while not gate.recovery_silent:
        assert not gate.answered(t)
        t += 100_000_000
    assert gate.recovering and "no recovery/end 8.1 s into the recovery" in gate.silent_reason
    assert t - 10_000_000_000 == 8_200_000_000  # the first state 8.1 s after the recovery's first one
    gate.on_end(t)  # the next recovery/end clears it
    assert not gate.recovering and not gate.recovery_silent and gate.recoveries_lost == 1


def test_the_agents_ranges_input_refuses_a_foreign_reading_and_stops(ros_context, executor, spin_until, tmp_path):
    agent = AgentNode(context=ros_context, parameter_overrides=SIM_TIME + [
        Parameter("checkpoint", value=str(tmp_path / "agent.pt")), Parameter("algorithm", value="dqn"),
        Parameter("input", value="ranges")])
    rig = SonarRig(ros_context)
    for node in (agent, rig):
        executor.add_node(node)
    assert spin_until(lambda: rig.connected(CMD_VEL_TOPIC, sonars=("front",)))
    reading(rig, "front", 0.10, 5.0, frame_id="base_link")  # hole 5, the agent's own sonar input
    assert spin_until(lambda: agent.bad_messages == 1 and rig.cmds)
    assert rig.cmds[-1].linear.x == 0.0 and agent.lineup.latest.get("front") is None


def test_crash_states_with_no_recovery_message_at_all_are_silent_after_the_timeout_too():  # hole 4
    # recovery/active=true never reached the agent (the node died while sending it): the grace fallbacks
    # between crash states must not hide that nobody frees the car.
    from qpicar_ros.core.recovery_gate import RecoveryGate
    gate = RecoveryGate(silence_ns=4_000_000_000)
    t = 0
    while not gate.recovery_silent:
        gate.answered(t, crash=True)
        gate.on_crash_state()
        t += 250_000_000
    assert gate.fallbacks >= 1 and t == 4_500_000_000
    gate.answered(t, crash=True)  # a grace fallback in between keeps it silent while the car is crashed
    assert gate.recovery_silent
    gate.answered(t + 250_000_000, crash=False)  # not even a free car ends it: only a recovery node's message
    assert gate.recovery_silent
    gate.on_active(False)  # a restarted recovery node
    assert not gate.recovery_silent


@pytest.mark.parametrize("env, reachable", [
    ({}, True),  # Jazzy's default range: SUBNET
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, True),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}, False),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}, False),
    ({"ROS_LOCALHOST_ONLY": "1"}, False),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "192.168.0.7"}, True),
])
def test_the_sim_listens_for_another_hosts_graph_only_where_dds_reaches_one(env, reachable):
    from qpicar_ros.ros.ros_env import other_hosts_reachable
    assert other_hosts_reachable(env) is reachable
