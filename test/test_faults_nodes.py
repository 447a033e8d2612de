"""Fault injection into running nodes on an in-process executor (issue 13, 17, 22; msg_notes/faults.md)."""
import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.parameter import Parameter
from sonar_rig import CLEAR, SIM_TIME, SonarRig, handled, published, to_time

from qpicar_ros.core.layout import CMD_VEL_TOPIC, STATE_TOPIC
from qpicar_ros.hardware.config import fake_devices
from qpicar_ros.nodes.agent_node import AgentNode
from qpicar_ros.nodes.discretiser_node import DiscretiserNode
from qpicar_ros.nodes.hardware_node import QOS, HardwareNode

ADDR = 0x40


def test_80_non_finite_commands_stop_the_car_and_turn_the_drive_diagnostic_warn(ros_context, executor, spin_until):
    devices = fake_devices()
    node = HardwareNode(devices=devices, context=ros_context)
    probe = Node("probe", context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    bus = devices.i2c_factory(1)
    pub = probe.create_publisher(Twist, "cmd_vel", QOS)
    assert spin_until(lambda: pub.get_subscription_count() > 0)
    drive = next(s for s in node.diagnostics().status if s.name == "hardware: drive")
    assert drive.level == DiagnosticStatus.OK
    good = Twist()
    good.linear.x = 0.25
    pub.publish(good)
    assert spin_until(lambda: node.commands == 1 and not bus.counts(ADDR, 4)[2])
    for i in range(80):
        bad = Twist()
        bad.linear.x, bad.angular.z = (math.nan, 0.0) if i % 2 else (0.25, math.inf)
        pub.publish(bad)
        assert spin_until(lambda n=i + 1: node.bad_commands == n)  # one at a time: the QoS keeps the last 10
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 5)[2]  # motors held off
    drive = next(s for s in node.diagnostics().status if s.name == "hardware: drive")
    assert drive.level == DiagnosticStatus.WARN and "non-finite" in drive.message and "80" in drive.message
    assert {kv.key: kv.value for kv in drive.values}["bad_commands"] == "80"


# --- issue 22: a burst of sonar sets faster than the control rate does not make the agent act faster ------------
def test_a_burst_of_sonar_sets_at_836_hz_gets_one_action_per_control_period(ros_context, executor, spin_until,
                                                                            tmp_path):
    disc = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    agent = AgentNode(context=ros_context, parameter_overrides=SIM_TIME + [
        Parameter("checkpoint", value=str(tmp_path / "agent.npz"))])
    rig = SonarRig(ros_context)
    for node in (disc, agent, rig):
        executor.add_node(node)
    assert spin_until(lambda: rig.connected(STATE_TOPIC, CMD_VEL_TOPIC) and agent.count_publishers(STATE_TOPIC))
    commands = published(agent, CMD_VEL_TOPIC)
    states = handled(agent, STATE_TOPIC)

    def sonar_set(t):
        before = states.count
        rig.publish_clock(t)
        assert spin_until(lambda: abs(disc._now() - t) < 1e-9)
        rig.publish_ranges(t, CLEAR)
        assert spin_until(lambda: states.count > before), f"no state reached the agent at t={t}"

    t0, burst = 5.0, 1.0 / 836.0
    for i in range(400):  # 0.48 s of sensor time: at the control period (0.25 s) that is 2 actions, not 400
        sonar_set(t0 + i * burst)
    acted = commands.count
    assert 1 <= acted <= 3, f"{acted} actions for 400 states in {400 * burst:.2f} s"
    assert agent.tick.rate.dropped == 400 - acted
    learning = agent.diagnostic_statuses()[0]
    assert learning.level == DiagnosticStatus.WARN and "faster than the control period" in learning.message
    assert {kv.key: kv.value for kv in learning.values}["rate_dropped"] == str(400 - acted)
    # At the control rate again, every state is acted on.
    t = t0 + 400 * burst
    for i in range(1, 9):
        sonar_set(t + i * 0.25)
    assert commands.count == acted + 8


# --- issue 22: /clock's liveliness lost while /clock still comes is a late assertion, not a stopped sim ----------
def test_a_liveliness_loss_while_clock_still_ticks_is_no_stop_and_silence_after_it_is(ros_context, executor,
                                                                                      spin_until):
    import threading
    import time
    from types import SimpleNamespace

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from qpicar_ros.ros.liveliness import LIVE_CLOCK_PAUSE
    from qpicar_ros.ros.ros_wiring import CLOCK_QOS, LIVELINESS_LEASE, with_lease
    from sim_bridge.sim_params import SimParams

    disc = DiscretiserNode(context=ros_context, parameter_overrides=SIM_TIME)
    executor.add_node(disc)
    # The fake sim in a DDS participant of its own, as a sim process is (a publisher in the watcher's own
    # participant shares its process and is not watched).
    sim_context = rclpy.Context()
    rclpy.init(context=sim_context)
    probe = Node("fake_sim", context=sim_context)
    sim_executor = SingleThreadedExecutor(context=sim_context)
    sim_executor.add_node(probe)
    def spin_sim():
        try:
            sim_executor.spin()
        except ExternalShutdownException:  # the context shut down at the test's end
            pass

    spinning = threading.Thread(target=spin_sim, daemon=True)
    clock_pub = probe.create_publisher(Clock, "/clock", with_lease(CLOCK_QOS))  # as the sim offers it
    ticks, last = [0], [time.monotonic()]

    def tick():
        ticks[0] += 1
        clock_pub.publish(Clock(clock=to_time(ticks[0])))
        last[0] = time.monotonic()

    timer = probe.create_timer(0.02, tick)
    spinning.start()
    watch = disc.clock_watch
    assert spin_until(lambda: watch.liveliness.subscription is not None and watch.liveliness.alive > 0)
    # What a loaded machine did under ros2 launch (the sim's DDS thread late by more than a third of the lease):
    # the event says lost while /clock ticks on. It used to stop the car and log ERROR for a live sim.
    watch.liveliness._changed(SimpleNamespace(alive_count=0, not_alive_count_change=1))
    assert watch.liveliness.lost
    def spin_for(seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
            assert not watch.stopped, watch.stopped

    spin_for(3 * LIVELINESS_LEASE)
    # And the whole sim process stalled past the lease while a lockstep sim waited for a command (the fault suite
    # at load 3-10): lost, and /clock silent for its longest live pause (lockstep_timeout). Still no stop.
    timer.cancel()
    watch.liveliness._changed(SimpleNamespace(alive_count=0, not_alive_count_change=1))
    spin_for(SimParams().lockstep_timeout)
    timer = probe.create_timer(0.02, tick)
    spin_for(3 * LIVELINESS_LEASE)
    timer.cancel()  # now the sim is silent for good, as a killed one: a lease past a live pause it is stopped
    assert spin_until(lambda: bool(watch.stopped), 2.0)
    assert "its publisher (the sim) is gone" in watch.stopped
    # The liveliness with the silence, not clock_timeout (2 s)
    assert LIVE_CLOCK_PAUSE + LIVELINESS_LEASE <= time.monotonic() - last[0] < 1.0
    rclpy.try_shutdown(context=sim_context)
    spinning.join(timeout=5.0)


# --- issue 22: the recovery's liveliness lost for less than a lease while not recovering is no silent recovery ---
FAKE_RECOVERY = """
import rclpy
from std_msgs.msg import Bool
from qpicar_ros.ros.ros_wiring import LATCHED, with_lease
rclpy.init()
node = rclpy.create_node("fake_recovery")
node.create_publisher(Bool, "recovery/active", with_lease(LATCHED)).publish(Bool(data=False))
rclpy.spin(node)
"""


def test_a_short_recovery_liveliness_loss_outside_a_recovery_does_not_stop_the_car(ros_context, executor, spin_until,
                                                                                   tmp_path):
    import subprocess
    import sys
    import time
    from types import SimpleNamespace

    from qpicar_ros.ros.ros_wiring import LIVELINESS_LEASE

    agent = AgentNode(context=ros_context, parameter_overrides=[
        Parameter("checkpoint", value=str(tmp_path / "agent.npz"))])
    executor.add_node(agent)
    # Its own process: a publisher in the agent's own DDS participant loses its liveliness 0.2 s after matching.
    recovery = subprocess.Popen([sys.executable, "-c", FAKE_RECOVERY])
    try:
        watch = agent.recovery_liveliness
        assert spin_until(lambda: watch.subscription is not None and watch.alive > 0, 60)
        # A late assertion on a loaded machine: lost, and back within the lease. The agent drives on.
        watch._changed(SimpleNamespace(alive_count=0, not_alive_count_change=1))
        spin_until(lambda: False, LIVELINESS_LEASE / 2)
        watch._changed(SimpleNamespace(alive_count=1, not_alive_count_change=0))
        spin_until(lambda: False, 2 * LIVELINESS_LEASE)
        assert not agent.gate.recovery_silent, agent.gate.trail
        # Lost for good (kill -9 outside a recovery): silent a lease after the loss, the car stopped.
        recovery.kill()
        assert spin_until(lambda: watch.lost, 5.0)
        t_lost = time.monotonic()
        assert spin_until(lambda: agent.gate.recovery_silent, 2.0)
        assert LIVELINESS_LEASE / 2 <= time.monotonic() - t_lost < 1.0
        assert "no liveliness" in agent.gate.silent_reason
    finally:
        recovery.kill()
        recovery.wait()
