"""The agent node on a real executor: the tick protocol, progress, bad input, checkpoints, sim time, ranges."""
import math

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from sonar_rig import Calls, handled, published
from std_msgs.msg import Bool, Float64MultiArray, Int32MultiArray, MultiArrayDimension

from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.layout import SONAR_BY_NAME, STATE_SENSORS
from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.checkpoint import CheckpointError
from qpicar_ros.nodes.agent_node import AgentNode
from qpicar_ros.ros.messages import Progress, RecoveryEnd, StateRecord, decode_record, encode_record, encode_state
from qpicar_ros.ros.ros_wiring import LATCHED

OPEN = (2, 2, 2, 2, 2)
CRASH = (2, -1, 2, 2, 2)


class Harness:
    """A test node playing discretiser and recovery, recording what the agent publishes."""

    def __init__(self, ros_context, executor, spin_until, agent):
        self.node = Node("harness", context=ros_context)
        self.agent, self.spin_until = agent, spin_until
        executor.add_node(agent)
        executor.add_node(self.node)
        self.state_pub = self.node.create_publisher(Int32MultiArray, "state", 10)
        self.active_pub = self.node.create_publisher(Bool, "recovery/active", LATCHED)
        self.end_pub = self.node.create_publisher(Float64MultiArray, "recovery/end", 10)
        self.last_stamp = 0.0
        self.clock_pub = self.node.create_publisher(Clock, "/clock", 1)
        self.range_pubs = {n: self.node.create_publisher(Range, SONAR_BY_NAME[n].topic, 10) for n in STATE_SENSORS}
        self.cmds, self.progress, self.diagnostics = [], [], []
        self.node.create_subscription(Twist, "cmd_vel", self.cmds.append, 10)
        self.node.create_subscription(Float64MultiArray, "agent/progress",
                                      lambda m: self.progress.append(decode_record(Progress, m)), 10)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        assert spin_until(lambda: self.state_pub.get_subscription_count() and self.node.count_publishers("cmd_vel"))
        self.states_handled, self.agent_cmds = handled(agent, "state"), published(agent, "cmd_vel")

    def send(self, levels, crash=False, stamp=0.0, expect_cmd=True):
        """Publish one state; wait for its command, or make sure none comes."""
        n, handled_before, published_before = len(self.cmds), self.states_handled.count, self.agent_cmds.count
        self.last_stamp = stamp
        sec = int(stamp)
        self.state_pub.publish(encode_state(StateRecord(tuple(levels), crash, sec, int((stamp - sec) * 1e9))))
        if expect_cmd:
            assert self.spin_until(lambda: len(self.cmds) > n), "no cmd_vel for a state"
        else:
            assert self.spin_until(lambda: self.states_handled.count > handled_before), "the agent never got the state"
            assert self.agent_cmds.count == published_before and len(self.cmds) == n, (
                "cmd_vel where the agent must be silent")
        return self.cmds[-1] if expect_cmd else None

    def set_recovering(self, active: bool, end_stamp: float | None = None):
        """Play the recovery node: active=true, or its end (recovery/end for the last state sent, then false)."""
        if not active:
            end = self.last_stamp if end_stamp is None else end_stamp
            sec = int(end)
            self.end_pub.publish(encode_record(RecoveryEnd(self.agent.core.episode + 1, sec,
                                                           int(round((end - sec) * 1e9)))))
        self.active_pub.publish(Bool(data=active))
        assert self.spin_until(lambda: self.agent.core.recovering == active)

    def crash_and_recover(self, stamp=0.0):
        self.send(CRASH, crash=True, stamp=stamp, expect_cmd=False)
        self.set_recovering(True)
        self.set_recovering(False)


def make_agent(ros_context, tmp_path, **params):
    suffix = ".pt" if params.get("algorithm") == "dqn" else ".npz"
    params.setdefault("checkpoint", str(tmp_path / f"agent{suffix}"))
    params.setdefault("control_period", 0.0)  # the protocol tests send states at any stamps: no rate guard
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    return AgentNode(context=ros_context, parameter_overrides=overrides)


@pytest.fixture
def harness(ros_context, executor, spin_until, tmp_path, request):
    params = getattr(request, "param", {})
    return Harness(ros_context, executor, spin_until, make_agent(ros_context, tmp_path, **params))


def test_one_command_per_state_silent_on_crash_and_during_recovery(harness):
    car = CarModel()
    expected = {car.action_twist(a) for a in range(3)}
    for i in range(5):
        cmd = harness.send(OPEN, stamp=i * 0.1)
        assert (cmd.linear.x, cmd.angular.z) in expected
    harness.send(CRASH, crash=True, stamp=0.5, expect_cmd=False)
    assert harness.spin_until(lambda: len(harness.progress) == 1)
    assert harness.progress[0].episode == 1
    harness.set_recovering(True)
    harness.send(OPEN, stamp=0.6, expect_cmd=False)  # dropped while recovering
    harness.set_recovering(False)
    harness.send(OPEN, stamp=0.9)  # the next episode starts here
    assert len(harness.cmds) == 6
    assert harness.agent.core.dropped_states == 1


def test_progress_and_diagnostics_report_the_episode(harness):
    harness.send(OPEN)
    harness.send(CRASH, crash=True, expect_cmd=False)
    assert harness.spin_until(lambda: harness.progress)
    p = harness.progress[0]
    assert p.episode == 1 and p.epsilon == pytest.approx(0.695)
    assert harness.spin_until(lambda: any(s.name == "agent: learning" for d in harness.diagnostics
                                          for s in d.status), timeout=3.0)
    values = {kv.key: kv.value for d in harness.diagnostics for s in d.status for kv in s.values}
    assert values["algorithm"] == "qlearning" and float(values["latency_median_ms"]) >= 0.0


def test_bad_state_is_counted_and_stops_the_car(harness):
    msg = Int32MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="something,else", size=2, stride=2)]
    msg.data = [1, 2]
    harness.state_pub.publish(msg)
    assert harness.spin_until(lambda: harness.cmds)
    assert (harness.cmds[-1].linear.x, harness.cmds[-1].angular.z) == (0.0, 0.0)
    assert harness.agent.bad_messages == 1
    harness.send(OPEN)  # still alive and driving
    assert harness.cmds[-1].linear.x > 0


def test_checkpoint_is_written_on_shutdown_and_continued(ros_context, executor, spin_until, tmp_path):
    agent = make_agent(ros_context, tmp_path)
    h = Harness(ros_context, executor, spin_until, agent)
    for i in range(3):
        h.send(OPEN, stamp=2.0 * i)
        h.crash_and_recover(stamp=2.0 * i + 1.0)
    executor.remove_node(agent)
    agent.destroy_node()
    meta, _ = checkpoint.load(tmp_path / "agent.npz", "qtable")
    assert meta["episode"] == 3 and meta["run_id"] == agent.core.run_id
    again = make_agent(ros_context, tmp_path)
    assert again.core.episode == 3 and again.core.run_id == agent.core.run_id
    again.destroy_node()


def test_autosave_every_n_episodes(harness, tmp_path):
    harness.agent.autosave_every = 2
    for i in range(2):
        harness.send(OPEN, stamp=2.0 * i)
        harness.crash_and_recover(stamp=2.0 * i + 1.0)
    assert harness.spin_until(lambda: (tmp_path / "agent.npz").exists())
    assert harness.agent.saves == 1


def test_foreign_checkpoint_refuses_to_start_and_is_left_alone(ros_context, tmp_path):
    path = tmp_path / "agent.npz"
    path.write_bytes(b"not mine")
    with pytest.raises(CheckpointError, match="not a qpicar_ros checkpoint"):
        make_agent(ros_context, tmp_path)
    assert path.read_bytes() == b"not mine"


def test_dqn_checkpoint_for_qlearning_agent_is_refused(ros_context, tmp_path):
    path = tmp_path / "agent.npz"
    AgentCore(AgentConfig(algorithm="dqn")).save(path)
    before = path.read_bytes()
    with pytest.raises(CheckpointError, match="expected 'qtable'"):
        make_agent(ros_context, tmp_path)
    assert path.read_bytes() == before


@pytest.mark.parametrize("harness", [{"use_sim_time": True}], indirect=True)
def test_sim_time_episode_duration_is_in_simulated_seconds(harness):
    def at(t):
        harness.clock_pub.publish(Clock(clock=_time_msg(t)))
        assert harness.spin_until(lambda: abs(harness.agent._now() - t) < 1e-6)

    at(100.0)
    harness.send(OPEN, stamp=100.0)
    at(112.5)
    harness.send(CRASH, crash=True, stamp=112.5, expect_cmd=False)
    assert harness.spin_until(lambda: harness.progress)
    assert harness.progress[0].duration == pytest.approx(12.5)


@pytest.mark.parametrize("harness", [{"algorithm": "dqn", "input": "ranges"}], indirect=True)
def test_ranges_input_waits_for_the_ranges_of_the_state(harness):
    stamp = 3.0
    harness.send(OPEN, stamp=stamp, expect_cmd=False)  # ranges not there yet: the state is held
    for name, pub in harness.range_pubs.items():
        msg = Range(range=1.0 if name == "front" else math.inf, min_range=0.02, max_range=2.55)
        msg.header.stamp, msg.header.frame_id = _time_msg(stamp), SONAR_BY_NAME[name].frame_id
        pub.publish(msg)
    assert harness.spin_until(lambda: harness.cmds), "the held state was not decided once its ranges arrived"


def _time_msg(t):
    from builtin_interfaces.msg import Time

    sec = int(t)
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))


@pytest.mark.parametrize("harness", [{"algorithm": "dqn", "input": "ranges"}], indirect=True)
def test_ranges_input_state_without_its_ranges_is_dropped_not_doubled(harness):
    def ranges_at(stamp, value=1.0):
        for name, pub in harness.range_pubs.items():
            msg = Range(range=value, min_range=0.02, max_range=2.55)
            msg.header.stamp, msg.header.frame_id = _time_msg(stamp), SONAR_BY_NAME[name].frame_id
            pub.publish(msg)

    ranges_at(1.0)
    assert harness.spin_until(lambda: harness.agent.lineup.ready(1_000_000_000))  # integer ns
    harness.send(OPEN, stamp=1.0)  # lined up: decided at once
    harness.send(OPEN, stamp=2.0, expect_cmd=False)  # held: no ranges at 2.0 yet
    harness.send(OPEN, stamp=3.0, expect_cmd=False)  # the held one is dropped, not answered late
    assert harness.agent.misaligned_states == 1
    ranges_at(3.0, value=math.nan)  # invalid readings still complete the set, with the last valid range
    assert harness.spin_until(lambda: len(harness.cmds) == 2)
    assert harness.agent.lineup.ranges()["front"] == 1.0


def test_state_of_the_tick_recovery_ended_on_gets_no_second_command(harness):
    # recovery/end may overtake the state of the same tick; recovery already sent that tick's stop.
    harness.send(CRASH, crash=True, stamp=4.0, expect_cmd=False)
    harness.set_recovering(True)
    harness.set_recovering(False, end_stamp=5.0)
    harness.send(OPEN, stamp=5.0, expect_cmd=False)
    assert harness.agent.gate.states_answered_by_recovery == 1
    harness.send(OPEN, stamp=5.25)  # the next tick is the agent's
    harness.send(OPEN, stamp=5.5)


def test_state_overtaking_recovery_end_is_answered_when_the_end_comes(harness):
    # The state of the first tick after recovery may reach the agent before recovery/end: the sim waits for
    # its command, so it is answered as soon as recovery/end arrives, not dropped.
    harness.send(CRASH, crash=True, stamp=4.0, expect_cmd=False)
    harness.set_recovering(True)
    harness.send(OPEN, stamp=5.25, expect_cmd=False)
    n = len(harness.cmds)
    harness.set_recovering(False, end_stamp=5.0)
    assert harness.spin_until(lambda: len(harness.cmds) == n + 1)
    harness.send(OPEN, stamp=5.5)


def test_recovery_active_false_alone_does_not_end_recovery(harness):
    # The Bool has no stamp and races the state of its tick: only recovery/end hands the ticks back.
    harness.send(CRASH, crash=True, stamp=1.0, expect_cmd=False)
    harness.set_recovering(True)
    harness.active_pub.publish(Bool(data=False))
    harness.send(OPEN, stamp=1.25, expect_cmd=False)
    assert harness.agent.core.recovering


def test_crash_without_a_recovery_node_resumes_after_the_grace_states(harness):
    harness.send(CRASH, crash=True, stamp=1.0, expect_cmd=False)
    grace = harness.agent.gate.grace
    for i in range(grace):
        harness.send(OPEN, stamp=1.25 + 0.25 * i, expect_cmd=False)
    harness.send(OPEN, stamp=1.25 + 0.25 * grace)
    assert harness.agent.gate.fallbacks == 1


@pytest.mark.parametrize("harness", [{"algorithm": "dqn", "input": "ranges", "use_sim_time": True}], indirect=True)
def test_ranges_input_takes_the_readings_its_ticks_sonar_set_names(harness):
    """Readings stamped with their capture times, further before the state than ranges_window, some stamped 0
    (pinged before the simulation's time 0): the state's ranges are the ones the tick's sonar/set names."""
    from qpicar_ros.core.layout import SONAR_SET_TOPIC
    from qpicar_ros.ros.messages import SonarSetEncoder

    set_pub = harness.node.create_publisher(Float64MultiArray, SONAR_SET_TOPIC, 10)
    assert harness.spin_until(lambda: set_pub.get_subscription_count() == 1)
    harness.clock_pub.publish(Clock(clock=_time_msg(0.25)))
    assert harness.spin_until(lambda: abs(harness.agent._now() - 0.25) < 1e-9)
    captures = {name: (0.0 if name in ("left", "right") else 0.03 + 0.06 * i) for i, name in enumerate(STATE_SENSORS)}
    ranges = {name: 0.3 + 0.1 * i for i, name in enumerate(STATE_SENSORS)}
    harness.send(OPEN, stamp=0.25, expect_cmd=False)  # held: its set has not come
    for name, pub in harness.range_pubs.items():
        msg = Range(range=ranges[name], min_range=0.02, max_range=2.55)
        msg.header.stamp, msg.header.frame_id = _time_msg(captures[name]), SONAR_BY_NAME[name].frame_id
        pub.publish(msg)
    assert harness.spin_until(lambda: all(n in harness.agent.lineup.latest for n in STATE_SENSORS))
    assert not harness.cmds  # the readings alone do not make the set
    set_pub.publish(SonarSetEncoder().encode(250_000_000, {n: round(t * 1e9) for n, t in captures.items()}))
    assert harness.spin_until(lambda: harness.cmds), "the held state was not decided once its set was complete"
    assert harness.agent.lineup.ranges() == pytest.approx(ranges)


def _drive_car_input(ros_context, executor, spin_until, checkpoint, source):
    """Two ticks of an input=car agent, the readings as the sim graph brings them, from `source`: "ranges" (each
    reading as a Range at its capture stamp, then the tick's sonar/set), "set" (the set alone, which carries them:
    readings_from_set) or "state" (the state alone, which carries its set: readings_from_state); what it did."""
    from qpicar_ros.core.layout import SONAR_MAX_RANGE, SONAR_MIN_RANGE, SONAR_SET_TOPIC
    from qpicar_ros.ros.messages import SonarSetEncoder, SonarSetStamps

    agent = make_agent(ros_context, checkpoint.parent, algorithm="cem", input="car", use_sim_time=True,
                       checkpoint=str(checkpoint), readings_from_set=source == "set",
                       readings_from_state=source == "state")
    harness = Harness(ros_context, executor, spin_until, agent)
    set_pub = harness.node.create_publisher(Float64MultiArray, SONAR_SET_TOPIC, 10)
    if source != "state":
        assert spin_until(lambda: set_pub.get_subscription_count() == 1)
    encoder, seen = SonarSetEncoder(readings=True), []
    decided = Calls([(agent, "command")])  # the answers to states (a cmd_vel may also be a stop)
    for k, tick in enumerate((0.25, 0.5)):
        harness.clock_pub.publish(Clock(clock=_time_msg(tick)))
        assert spin_until(lambda t=tick: abs(agent._now() - t) < 1e-9)
        captures = {name: round((tick - 0.2 + 0.03 * i) * 1e9) for i, name in enumerate(STATE_SENSORS)}
        # float32 values, as the sim's: a Range's field is float32, and the set carries that value.
        ranges = {name: 0.25 + 0.125 * i + 0.0625 * k for i, name in enumerate(STATE_SENSORS)}
        if source == "state":
            limits = (float(np.float32(SONAR_MIN_RANGE)), float(np.float32(SONAR_MAX_RANGE)))
            sonar_set = SonarSetStamps(round(tick * 1e9), captures, ranges, limits)
            harness.state_pub.publish(encode_state(StateRecord.at(OPEN, False, round(tick * 1e9)), sonar_set))
            assert spin_until(lambda n=k: decided.count == n + 1 and len(harness.cmds) == n + 1), (
                "the state that carries its readings was not decided")
        else:
            harness.send(OPEN, stamp=tick, expect_cmd=False)  # held: its set has not come
        if source == "ranges":
            for name, pub in harness.range_pubs.items():
                msg = Range(radiation_type=Range.ULTRASOUND, range=ranges[name], min_range=SONAR_MIN_RANGE,
                            max_range=SONAR_MAX_RANGE)
                msg.header.stamp, msg.header.frame_id = _time_msg(captures[name] * 1e-9), SONAR_BY_NAME[name].frame_id
                pub.publish(msg)
        if source != "state":
            set_pub.publish(encoder.encode(round(tick * 1e9), captures, ranges, (SONAR_MIN_RANGE, SONAR_MAX_RANGE)))
        assert spin_until(lambda n=k: decided.count == n + 1 and len(harness.cmds) == n + 1), (
            "the held state was not decided by its set")
        cmd, (observation, action) = harness.cmds[-1], agent.core._pending
        seen.append(((cmd.linear.x, cmd.angular.z), action, observation.tolist(), agent.lineup.ranges()))
    subscribers = (harness.node.count_subscribers(SONAR_BY_NAME["front"].topic),
                   harness.node.count_subscribers(SONAR_SET_TOPIC))
    assert agent.bad_messages == 0 and agent.misaligned_states == 0
    for node in (agent, harness.node):
        executor.remove_node(node)
        node.destroy_node()
    return seen, subscribers


def test_readings_from_set_or_state_give_the_car_input_the_states_the_ranges_give(ros_context, executor, spin_until,
                                                                                  tmp_path):
    """readings_from_set:=true: no Range subscription, each state's ranges (and their ages) from its tick's
    sonar/set alone; readings_from_state:=true (the sim graph): no sonar topic at all, from the state alone. The
    agent acts as on the same readings as Ranges."""
    from_ranges, range_subscribers = _drive_car_input(ros_context, executor, spin_until, tmp_path / "a.npz", "ranges")
    from_set, set_subscribers = _drive_car_input(ros_context, executor, spin_until, tmp_path / "b.npz", "set")
    from_state, state_subscribers = _drive_car_input(ros_context, executor, spin_until, tmp_path / "c.npz", "state")
    assert from_set == from_ranges and from_state == from_ranges
    assert range_subscribers == (1, 1) and set_subscribers == (0, 1) and state_subscribers == (0, 0)


@pytest.mark.parametrize("harness", [{"algorithm": "cem", "input": "car", "use_sim_time": True,
                                      "readings_from_state": True}], indirect=True)
def test_readings_from_state_a_state_without_readings_is_counted_not_used(harness):
    harness.clock_pub.publish(Clock(clock=_time_msg(0.25)))
    assert harness.spin_until(lambda: abs(harness.agent._now() - 0.25) < 1e-9)
    harness.send(OPEN, stamp=0.25, expect_cmd=True)  # the plain layout: the stop of a bad message, no action
    assert harness.agent.readings.states_without_readings == 1 and harness.agent.core._pending is None
    assert harness.cmds[-1].linear.x == 0.0 and harness.cmds[-1].angular.z == 0.0


@pytest.mark.parametrize("harness", [{"algorithm": "cem", "input": "car", "use_sim_time": True,
                                      "readings_from_set": True}], indirect=True)
def test_readings_from_set_a_set_without_readings_is_counted_not_used(harness):
    from qpicar_ros.core.layout import SONAR_SET_TOPIC
    from qpicar_ros.ros.messages import SonarSetEncoder

    set_pub = harness.node.create_publisher(Float64MultiArray, SONAR_SET_TOPIC, 10)
    assert harness.spin_until(lambda: set_pub.get_subscription_count() == 1)
    harness.clock_pub.publish(Clock(clock=_time_msg(0.25)))
    assert harness.spin_until(lambda: abs(harness.agent._now() - 0.25) < 1e-9)
    sets = handled(harness.agent, SONAR_SET_TOPIC)
    harness.send(OPEN, stamp=0.25, expect_cmd=False)  # held: its set has not come
    set_pub.publish(SonarSetEncoder().encode(250_000_000, dict.fromkeys(STATE_SENSORS, 200_000_000)))  # stamps only
    assert harness.spin_until(lambda: sets.count == 1)
    assert harness.agent.readings.sets.malformed == 1 and not harness.cmds
    harness.send(OPEN, stamp=0.5, expect_cmd=False)  # the node still runs; the state without ranges is dropped
    assert harness.agent.misaligned_states == 1


def test_warnings_throttled_and_not_from_the_tick_never_kill_the_node(ros_context, tmp_path):
    """rclpy keeps one set of logging filters per call site: one line logging throttled and unthrottled raised
    ValueError and killed the agent mid-training (the rate guard's drop, then a recovery fallback)."""
    node = make_agent(ros_context, tmp_path)
    try:
        for throttle in (True, False, True, False):
            node.warn(f"throttle={throttle}", throttle)
    finally:
        node.destroy_node()
