"""The sim node over real DDS in one executor: Range topics, cmd_vel, lockstep ticks, /clock."""
import math
from pathlib import Path

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from qpicar_ros.core.layout import (
    CMD_VEL_TOPIC,
    CONTACT_TOPIC,
    ODOM_TOPIC,
    SONAR_MAX_RANGE,
    SONAR_MIN_RANGE,
    SONAR_SET_TOPIC,
    SONARS,
)
from qpicar_ros.core.sonar_input import capture_stamps
from qpicar_ros.ros.messages import decode_sonar_set, stamp_ns
from sim_bridge.sim_node import SENSOR_QOS, SimNode
from sim_bridge.world import WorldConfig


class Probe(Node):
    """Records everything the sim publishes and sends it commands."""

    def __init__(self, stamped=False, **kwargs):
        super().__init__("probe", **kwargs)
        self.ranges = {s.name: [] for s in SONARS}
        self.clocks, self.odoms, self.contacts, self.sets = [], [], [], []
        self.create_subscription(Float64MultiArray, SONAR_SET_TOPIC, lambda m: self.sets.append(decode_sonar_set(m)),
                                 SENSOR_QOS)
        for s in SONARS:
            self.create_subscription(Range, s.topic, lambda m, n=s.name: self.ranges[n].append(m), SENSOR_QOS)
        self.create_subscription(Clock, "/clock", lambda m: self.clocks.append(_seconds(m.clock)), 10)
        self.create_subscription(Odometry, ODOM_TOPIC, self.odoms.append, SENSOR_QOS)
        self.create_subscription(Bool, CONTACT_TOPIC, lambda m: self.contacts.append(m.data), SENSOR_QOS)
        self.cmd_pub = self.create_publisher(TwistStamped if stamped else Twist, CMD_VEL_TOPIC, SENSOR_QOS)
        self.stamped = stamped

    def send(self, linear_x, angular_z, stamp_ns=0):
        msg = TwistStamped() if self.stamped else Twist()
        twist = msg.twist if self.stamped else msg
        if self.stamped:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        twist.linear.x, twist.angular.z = float(linear_x), float(angular_z)
        self.cmd_pub.publish(msg)


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def command_one_tick(sim, probe, spin_until, linear_x, angular_z) -> Odometry:
    """Send one command and wait until the probe has the odometry of the tick it caused."""
    ticks = sim.ticks
    probe.send(linear_x, angular_z)
    assert spin_until(lambda: sim.ticks == ticks + 1 and probe.odoms
                      and _seconds(probe.odoms[-1].header.stamp) == pytest.approx(sim.world.time))
    return probe.odoms[-1]


def _pose(odom: Odometry) -> tuple[float, float, float]:
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    return p.x, p.y, 2.0 * math.atan2(q.z, q.w)


@pytest.fixture
def graph(ros_context, executor, spin_until):
    """make(stamped=False, **sim_params) -> (sim, probe), both spinning in the test executor, connected."""

    def make(stamped=False, **params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        probe = Probe(stamped=stamped, context=ros_context)
        executor.add_node(probe)
        sim = SimNode(context=ros_context, parameter_overrides=overrides)
        executor.add_node(sim)
        assert spin_until(lambda: probe.cmd_pub.get_subscription_count() == 1
                          and all(sim.count_subscribers(s.topic) == 1 for s in SONARS))
        return sim, probe

    return make


def test_publishes_well_formed_ranges_on_all_six_topics(graph, spin_until):
    # The ideal profile reads every sonar at the tick's instant (the car profile's capture stamps: below).
    sim, probe = graph(mode="realtime", real_time_factor=50.0, profile="ideal")
    assert spin_until(lambda: all(len(v) >= 3 for v in probe.ranges.values()))
    for sonar in SONARS:
        for msg in probe.ranges[sonar.name]:
            assert msg.header.frame_id == sonar.frame_id
            assert msg.radiation_type == Range.ULTRASOUND
            assert msg.field_of_view == pytest.approx(2 * sim.world.config.sonar_half_angle)
            assert msg.min_range == pytest.approx(SONAR_MIN_RANGE) and msg.max_range == pytest.approx(SONAR_MAX_RANGE)
            # Inside the 1.45 m arena every sonar sees the wall within range, to 1 cm.
            assert SONAR_MIN_RANGE <= msg.range <= 1.46
            assert round(msg.range * 100) == pytest.approx(msg.range * 100, abs=1e-3)
    # All six of a tick carry that tick's stamp.
    stamps = [[_seconds(m.header.stamp) for m in probe.ranges[s.name][:3]] for s in SONARS]
    assert all(s == stamps[0] for s in stamps)


def test_each_sonar_set_carries_the_readings_its_ranges_carry_and_a_range_goes_only_to_a_subscriber(
        ros_context, executor, graph, spin_until):
    """readings_from_set: the sim graph's discretiser and recovery read the readings from sonar/set, so they must be
    the Ranges' values exactly (float32); a Range topic nobody subscribes is not sent (issue 23: the sim's cost)."""
    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0, profile="car")
    for _ in range(3):
        command_one_tick(sim, probe, spin_until, 0.2, 0.3)
    assert spin_until(lambda: len(probe.sets) >= 4 and all(len(v) >= 4 for v in probe.ranges.values()))
    for k, s in enumerate(probe.sets[:4]):
        assert s.range_limits == (probe.ranges["front"][k].min_range, probe.ranges["front"][k].max_range)
        for name, msgs in probe.ranges.items():
            assert s.readings[name] == msgs[k].range and s.captures[name] == stamp_ns(msgs[k])
    probe.destroy_subscription(next(sub for sub in probe.subscriptions if sub.topic_name == "/sonar/rear"))
    assert spin_until(lambda: sim.count_subscribers("sonar/rear") == 0)
    publishes = {p.topic_name: 0 for p in sim.range_pubs}
    for pub in sim.range_pubs:
        pub.publish = lambda msg, t=pub.topic_name: publishes.__setitem__(t, publishes[t] + 1)
    command_one_tick(sim, probe, spin_until, 0.2, 0.0)
    assert publishes == {**dict.fromkeys(publishes, 1), "/sonar/rear": 0}


def test_clock_advances_in_realtime_mode(graph, spin_until):
    sim, probe = graph(mode="realtime", real_time_factor=50.0)
    assert spin_until(lambda: len(probe.clocks) >= 5)
    # Whole periods, forward (/clock keeps only the last sample: a slow reader may skip one, never see it go back).
    periods = [(b - a) / sim.world.config.control_period for a, b in zip(probe.clocks, probe.clocks[1:], strict=False)]
    assert all(p >= 1 - 1e-9 and p == pytest.approx(round(p)) for p in periods)


def test_twist_moves_the_car_as_commanded(graph, spin_until):
    # The ideal world: instant steering and speed.
    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0, sonar_noise_std=0.0, profile="ideal")
    sim.world.set_pose(0.0, 0.0, 0.5)
    period = sim.world.config.control_period
    for _ in range(4):
        odom = command_one_tick(sim, probe, spin_until, 0.2, 0.0)
    x, y, yaw = _pose(odom)
    assert (x, y, yaw) == pytest.approx((0.8 * period * math.cos(0.5), 0.8 * period * math.sin(0.5), 0.5))
    assert probe.odoms[-1].twist.twist.linear.x == pytest.approx(0.2)
    assert probe.odoms[-1].header.frame_id == "odom" and probe.odoms[-1].child_frame_id == "base_link"
    # A left turn turns left (REP 103: positive angular.z is counter-clockwise).
    odom = command_one_tick(sim, probe, spin_until, 0.2, 1.0)
    assert _pose(odom)[2] == pytest.approx(0.5 + 1.0 * period)
    assert probe.contacts[-1] is False


def test_lockstep_advances_exactly_one_period_per_command(graph, spin_until, executor):
    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0)
    period = sim.world.config.control_period
    assert spin_until(lambda: sim.ticks == 1)  # tick 0 at start-up; then nothing until a command arrives
    for k in range(1, 6):
        probe.send(0.1, 0.0)
        assert spin_until(lambda k=k: len(probe.clocks) >= 1 and probe.clocks[-1] == pytest.approx(k * period))
    for _ in range(20):  # no command: no tick
        executor.spin_once(timeout_sec=0.01)
    assert sim.ticks == 6
    assert sim.world.time == pytest.approx(5 * period)
    assert len(probe.ranges["front"]) == len(probe.clocks)


def test_lockstep_timeout_advances_with_a_zero_command_and_reports_a_silent_commander(graph, spin_until):
    sim, probe = graph(mode="lockstep", lockstep_timeout=0.05, sonar_noise_std=0.0, profile="ideal")  # instant speed
    sim.world.set_pose(0.0, 0.0, 0.0)
    assert spin_until(lambda: probe.cmd_pub.get_subscription_count() > 0)
    probe.send(0.2, 0.0)
    assert spin_until(lambda: sim.last_result.pose[0] > 0.0 and sim.silent_ticks >= 3)
    # Exactly one tick was commanded (0.2 m/s for one period); every timed-out tick, before or after it, held
    # the car still instead of driving on with the last command (issue 13, 3), however many fired under load.
    assert sim.last_result.pose[0] == pytest.approx(0.2 * sim.world.config.control_period, abs=1e-9)
    assert sim.command == (0.0, 0.0) and sim.timeout_ticks >= 3
    level, message = sim.commander_status()
    assert level == DiagnosticStatus.ERROR and "silent commander" in message and f"{sim.silent_ticks} ticks" in message
    probe.send(0.0, 0.0)  # a command ends the silence
    assert spin_until(lambda: sim.silent_ticks < 2 and sim.commander_status()[0] == DiagnosticStatus.OK)


def test_realtime_cmd_timeout_stops_the_car_and_reports_a_silent_commander(graph, spin_until):
    sim, probe = graph(mode="realtime", real_time_factor=20.0, cmd_timeout=0.5, sonar_noise_std=0.0)
    sim.world.set_pose(0.0, 0.0, 0.0)
    probe.send(0.2, 0.0)
    assert spin_until(lambda: sim.command == (0.2, 0.0))
    assert spin_until(lambda: sim.timeout_stops > 0)
    # The first tick past cmd_timeout (sim s) without a command is a stop, and the diagnostic says why.
    assert sim.command == (0.0, 0.0) and sim.world.time - sim.command_time > 0.5
    x = sim.last_result.pose[0]
    assert spin_until(lambda: sim.timeout_stops > 3)
    assert sim.last_result.pose[0] == pytest.approx(x, abs=0.01)  # only the wheels' run-out, no driving on
    level, message = sim.commander_status()
    assert level == DiagnosticStatus.ERROR and "silent commander" in message and "car stopped" in message


def test_twist_stamped_is_selectable(graph, spin_until):
    sim, probe = graph(stamped=True, mode="lockstep", lockstep_timeout=30.0, use_stamped_cmd_vel=True)
    before = sim.world.pose
    probe.send(-0.2, 0.0)
    assert spin_until(lambda: sim.ticks == 2)
    assert sim.world.pose[0] < before[0] if math.cos(before[2]) > 0 else sim.world.pose[0] > before[0]


def test_lockstep_takes_one_stamped_command_per_tick_and_drops_late_ones(graph, spin_until, executor):
    # Two nodes answering the same tick (or a command arriving after a timeout tick) must not start a second
    # tick chain: only the first command stamped with the current tick advances the world.
    sim, probe = graph(stamped=True, mode="lockstep", lockstep_timeout=30.0, use_stamped_cmd_vel=True)
    assert spin_until(lambda: sim.ticks == 1)
    probe.send(0.1, 0.0, stamp_ns=sim.tick_ns)
    assert spin_until(lambda: sim.ticks == 2)
    late = sim.tick_ns - round(sim.world.config.control_period * 1e9)
    probe.send(0.1, 0.0, stamp_ns=late)  # answers tick 1 again
    assert spin_until(lambda: sim.stale_commands == 1)
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    assert sim.ticks == 2
    probe.send(0.1, 0.0, stamp_ns=sim.tick_ns)
    assert spin_until(lambda: sim.ticks == 3)


def test_non_finite_command_stops_the_car_and_is_counted(graph, spin_until):
    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0)
    before = sim.world.pose
    probe.send(math.nan, 0.0)
    assert spin_until(lambda: sim.ticks == 2)
    assert sim.bad_commands == 1 and sim.world.pose == before


def test_reset_service_moves_the_car_to_a_new_pose(graph, spin_until, ros_context, executor):
    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0)
    client = probe.create_client(Trigger, "sim/reset")
    assert spin_until(client.service_is_ready)
    before = sim.world.pose
    future = client.call_async(Trigger.Request())
    assert spin_until(future.done)
    assert future.result().success and sim.world.pose != before


def test_obstacle_parameters_are_read_as_groups(graph):
    sim, _ = graph(mode="lockstep", lockstep_timeout=30.0, circle_obstacles=[0.3, 0.0, 0.05, -0.3, 0.0, 0.05])
    assert sim.world.config.circle_obstacles == ((0.3, 0.0, 0.05), (-0.3, 0.0, 0.05))


def test_config_yaml_declares_every_parameter_with_the_code_defaults(ros_context):
    config = yaml.safe_load(Path(__file__).parent.parent.joinpath("config", "sim.yaml").read_text())
    values = config["sim"]["ros__parameters"]
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
    try:
        declared = set(sim._parameters) - {"use_sim_time", "start_type_description_service"}
        # commented out: empty lists (an empty arena; any reader of sonar/set)
        assert declared - set(values) == {"circle_obstacles", "segment_obstacles", "hold_for_readers"}
        assert sim.world.config == WorldConfig()  # the YAML repeats the code's defaults
        assert sim.mode == "realtime"
    finally:
        sim.destroy_node()


def test_use_sim_time_is_refused_and_the_sim_still_ticks(graph, spin_until):
    sim, probe = graph(mode="realtime", real_time_factor=50.0, use_sim_time=True)
    assert sim.get_parameter("use_sim_time").value is False
    assert spin_until(lambda: len(probe.clocks) >= 3)


def test_inconsistent_parameters_are_refused_with_a_clear_error(ros_context):
    with pytest.raises(ValueError, match="sonar_min_range"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("sonar_min_range", value=0.9),
                                                          Parameter("sonar_max_range", value=0.5)])
    with pytest.raises(ValueError, match="groups of 3"):
        SimNode(context=ros_context, parameter_overrides=[Parameter("circle_obstacles", value=[0.1, 0.2])])


def test_lockstep_node_reproduces_the_headless_world_exactly(graph, spin_until):
    import numpy as np

    from sim_bridge.world import World

    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0, seed=5)
    commands = [(0.25, 1.7), (0.25, 0.0), (-0.25, -1.0), (0.25, -1.7)] * 3
    for linear_x, angular_z in commands:
        command_one_tick(sim, probe, spin_until, linear_x, angular_z)
    world = World(sim.world.config, seed=5)
    expected = [world.reset()] + [world.step(*c) for c in commands]
    # Each reading is stamped with its capture time (car profile: a held reading repeats its stamp), so the last
    # tick's front reading is the one stamped with that tick's capture time, and its value, in order.
    front = [(capture_stamps(r.capture_times)["front"], np.float32(r.readings["front"])) for r in expected[1:]]
    assert spin_until(lambda: [(stamp_ns(m), m.range) for m in probe.ranges["front"][-len(commands):]] == front)
    received = probe.ranges["front"][-len(commands):]
    # Range.range is float32; the same seed and commands give the same readings, tick for tick.
    assert [m.range for m in received] == [np.float32(r.readings["front"]) for r in expected[1:]]
    assert sim.world.pose == expected[-1].pose


def test_each_range_is_stamped_with_its_capture_time_and_the_tick_names_them(graph, spin_until):
    """The car profile's board pings its channels in turn: each Range carries its reading's capture time
    (StepResult.capture_times), and the tick's sonar/set carries the tick's stamp and those six stamps."""
    sim, probe = graph(mode="lockstep", lockstep_timeout=30.0, seed=3)
    results = []
    for _ in range(6):
        command_one_tick(sim, probe, spin_until, 0.25, 0.0)
        results.append(sim.last_result)
    tick_ns = [round(r.time * 1e9) for r in results]
    assert spin_until(lambda: [s.tick_ns for s in probe.sets[-6:]] == tick_ns)
    for result, stamps in zip(results, probe.sets[-6:], strict=True):
        assert stamps.captures == capture_stamps(result.capture_times)
    for sonar in SONARS:
        # Every tick's reading of this sonar, stamped exactly with its channel's capture time.
        captures = [capture_stamps(r.capture_times)[sonar.name] for r in results]
        assert spin_until(lambda n=sonar.name, c=captures: [stamp_ns(m) for m in probe.ranges[n][-6:]] == c)
    last = results[-1].capture_times
    # The round robin: six different capture times, all before the tick, within one board cycle of it.
    cycle = sim.world.fidelity.sensing.ping_period * sim.world.fidelity.sensing.board_channels
    assert len(set(last.values())) == 6
    assert all(results[-1].time - cycle - sim.world.fidelity.sensing.ping_period <= t < results[-1].time
               for t in last.values())


def test_a_tick_that_races_the_contexts_shutdown_ends_quietly(ros_context):
    """Ctrl-C shuts the context down on rclpy's signal thread, possibly while a callback ticks (a combined test run
    saw the sim print a FATAL "publisher's context is invalid" as it stopped): the tick and the diagnostics
    publish nothing and raise nothing; before the shutdown they publish as usual."""
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep")])
    ticks = sim.ticks
    sim.publish(sim.world.step(0.0, 0.0))
    sim._publish_diagnostics()
    ros_context.try_shutdown()
    sim.publish(sim.world.step(0.0, 0.0))  # was: RCLError "publisher's context is invalid"
    sim._publish_diagnostics()
    assert sim.ticks == ticks + 2


def _held_sim(ros_context, executor, hold_timeout: float) -> tuple[SimNode, Node, list]:
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("lockstep_timeout", value=0.02),
        Parameter("hold_for_commander", value="commander"), Parameter("hold_timeout", value=hold_timeout)])
    reader, sets = Node("reader", context=ros_context), []
    reader.create_subscription(Float64MultiArray, SONAR_SET_TOPIC, lambda m: sets.append(decode_sonar_set(m)),
                               SENSOR_QOS)
    executor.add_node(sim)
    executor.add_node(reader)
    return sim, reader, sets


def test_hold_for_commander_keeps_tick_0_until_the_commander_publishes_cmd_vel(ros_context, executor, spin_until):
    # The sim graph's start-up: the agent (torch) comes up seconds after the sim. Without the hold the sim would
    # tick on its 0.02 s timeout with a zero command meanwhile: 15 ticks in the 0.3 s below.
    sim, reader, sets = _held_sim(ros_context, executor, hold_timeout=30.0)
    assert spin_until(lambda: sim.set_pub.get_subscription_count() > 0)
    assert not spin_until(lambda: sets, timeout=0.3)
    level, message = sim.commander_status()
    assert level == DiagnosticStatus.OK and message.endswith(f"commander's {CMD_VEL_TOPIC} publisher"), message
    sim._publish_diagnostics()  # its 1 s timer fires while a slow agent is still coming up
    reader.create_publisher(Twist, CMD_VEL_TOPIC, SENSOR_QOS)  # another cmd_vel publisher (recovery's) ...
    assert not spin_until(lambda: sets, timeout=0.3)
    commander = Node("commander", context=ros_context)
    commander.create_publisher(Twist, CMD_VEL_TOPIC, SENSOR_QOS)  # ... and the commander's
    executor.add_node(commander)
    assert spin_until(lambda: sets, timeout=10.0)
    assert sets[0].tick_ns == 0 and sim.timeout_ticks <= 1, (sets[0].tick_ns, sim.timeout_ticks)


def test_hold_for_commander_starts_without_one_after_hold_timeout(ros_context, executor, spin_until):
    sim, _reader, sets = _held_sim(ros_context, executor, hold_timeout=0.2)
    assert spin_until(lambda: len(sets) >= 3, timeout=10.0)  # tick 0, then the silent commander's timeout ticks
    assert sets[0].tick_ns == 0 and sim.timeout_ticks >= 2


def test_hold_for_readers_keeps_tick_0_until_each_named_node_reads_sonar_set(ros_context, executor, spin_until):
    # A recovery node not yet matched to sonar/set when tick 0 went out missed the first crash (the ticks are ms).
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("hold_for_commander", value="probe"),
        Parameter("hold_for_readers", value=["recovery"]), Parameter("hold_timeout", value=30.0)])
    probe = Probe(context=ros_context)  # publishes cmd_vel and reads sonar/set, but is not the recovery node
    executor.add_node(sim)
    executor.add_node(probe)
    assert not spin_until(lambda: probe.sets, timeout=0.5)
    recovery = Node("recovery", context=ros_context)
    recovery.create_subscription(Float64MultiArray, SONAR_SET_TOPIC, lambda _m: None, SENSOR_QOS)
    executor.add_node(recovery)
    assert spin_until(lambda: probe.sets, timeout=10.0) and probe.sets[0].tick_ns == 0
