"""Recording to MCAP: the ROS-free writer, a lockstep run recorded in-process, and `qpicar record` stopped by
Ctrl-C. Every recording is read back with rosbags, a reader independent of the `mcap` library that wrote it
(it decodes from the message definitions stored in the file, not from the installed message packages)."""
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Range

from qpicar_ros.cli.main import main as qpicar
from qpicar_ros.core.layout import CMD_VEL_TOPIC, ODOM_TOPIC, SONARS
from qpicar_ros.recording.subscriber import TAKE_PERIOD, TopicRecorder
from qpicar_ros.recording.writer import McapRecording
from qpicar_ros.ros.msgdefs import DELIMITER, full_definition
from qpicar_ros.ros.topic_probe import resolve_topic
from sim_bridge.sim_node import SENSOR_QOS, SimNode

TICKS = 25
RECORDED = ["/clock", *[f"/{s.topic}" for s in SONARS], "/sim/odom", "/sim/contact", "/cmd_vel"]


def read_back(path: Path) -> dict[str, list]:
    """topic -> [(log time ns, message type, decoded message)] by rosbags, from the file's own definitions."""
    out = {}
    with AnyReader([path]) as reader:
        for connection, log_time, raw in reader.messages():
            out.setdefault(connection.topic, []).append(
                (log_time, connection.msgtype, reader.deserialize(raw, connection.msgtype)))
        out["_connections"] = [(c.topic, c.msgtype, c.msgcount) for c in reader.connections]
    return out


@contextmanager
def mcap_reader(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        yield make_reader(f)


def stamp_ns(msg) -> int:
    stamp = msg.clock if hasattr(msg, "clock") else msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_definition_holds_every_nested_type_once_behind_rosbag2s_delimiter():
    text = full_definition("nav_msgs/msg/Odometry")
    assert text.startswith("# This represents an estimate of a position and velocity")
    nested = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert nested[0] == "MSG: std_msgs/msg/Header" and len(nested) == len(set(nested))
    assert {"MSG: builtin_interfaces/msg/Time", "MSG: geometry_msgs/msg/Quaternion",
            "MSG: geometry_msgs/msg/Vector3"} <= set(nested)
    assert text.count(DELIMITER + "\n") == len(nested)


def test_recording_is_complete_and_named_only_when_closed_and_never_overwrites(tmp_path):
    path = tmp_path / "r.mcap"
    rec = McapRecording(path)
    channel = rec.add_topic("/sonar/front", "sensor_msgs/msg/Range", full_definition("sensor_msgs/msg/Range"))
    from rclpy.serialization import serialize_message

    msg = Range(range=0.5)
    for k in range(3):
        msg.header.stamp.sec = k
        rec.write(channel, serialize_message(msg), log_time_ns=1_000 + k)
    assert not path.exists() and rec.partial_path.exists()  # under a hidden name while being written
    assert rec.close() == path
    assert not rec.partial_path.exists() and path.stat().st_mode & 0o044  # readable like any file
    got = read_back(path)
    assert got["_connections"] == [("/sonar/front", "sensor_msgs/msg/Range", 3)]
    assert [(t, m.header.stamp.sec, m.range) for t, _, m in got["/sonar/front"]] == [
        (1_000, 0, 0.5), (1_001, 1, 0.5), (1_002, 2, 0.5)]
    before = path.read_bytes()
    with pytest.raises(FileExistsError):
        McapRecording(path)
    assert qpicar(["record", "-o", str(path), "--duration", "0"]) == 1
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


class OdomResponder(Node):
    """Answers each odometry of the sim with one forward Twist, `ticks` times: a minimal lockstep driver."""

    def __init__(self, context, ticks: int):
        super().__init__("responder", context=context)
        self.left = ticks
        self.pub = self.create_publisher(Twist, CMD_VEL_TOPIC, SENSOR_QOS)
        self.create_subscription(Odometry, ODOM_TOPIC, lambda _: self.send(), SENSOR_QOS)

    def send(self) -> None:
        if self.left > 0:
            self.left -= 1
            self.pub.publish(Twist())  # standing still: every tick the same, nothing to crash into


def test_a_lockstep_run_is_recorded_message_for_message(ros_context, executor, spin_until, tmp_path):
    # The ideal profile reads every sonar at its tick, so each Range carries the tick's stamp (the car profile
    # stamps each with its capture time: test_sim_node).
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("mode", value="lockstep"),
                                                            Parameter("lockstep_timeout", value=30.0),
                                                            Parameter("profile", value="ideal")])
    node = Node("recorder", context=ros_context)
    path = tmp_path / "run.mcap"
    recording = McapRecording(path)
    recorder = TopicRecorder(node, recording, topics=[t.lstrip("/") for t in RECORDED])
    responder = OdomResponder(ros_context, TICKS)
    for n in (sim, node, responder):
        executor.add_node(n)
    # Everything subscribed before the first command: the sim waits (30 s timeout) until the responder starts it.
    assert spin_until(lambda: recorder.topics == sorted(RECORDED) and sim.count_subscribers(ODOM_TOPIC) == 2
                      and responder.pub.get_subscription_count() == 2, timeout=20.0)
    responder.send()
    expected = {t: TICKS for t in RECORDED}
    assert spin_until(lambda: {t: recording.counts[recording.channels[t]] for t in RECORDED} == expected,
                      timeout=30.0)
    recording.close()
    assert sim.ticks == 1 + TICKS  # tick 0 at start-up (before the recorder), then one per command

    got = read_back(path)
    period_ns = round(sim.world.config.control_period * 1e9)
    ticks_ns = [k * period_ns for k in range(1, TICKS + 1)]
    for topic in RECORDED:
        types = {msgtype for _, msgtype, _ in got[topic]}
        assert types == {{"/clock": "rosgraph_msgs/msg/Clock", "/sim/odom": "nav_msgs/msg/Odometry",
                          "/sim/contact": "std_msgs/msg/Bool", "/cmd_vel": "geometry_msgs/msg/Twist"}.get(
                              topic, "sensor_msgs/msg/Range")}
        assert len(got[topic]) == TICKS
        log_times = [t for t, _, _ in got[topic]]
        assert log_times == sorted(log_times)
        if topic not in ("/sim/contact", "/cmd_vel"):  # no header
            assert [stamp_ns(m) for _, _, m in got[topic]] == ticks_ns
    for sonar in SONARS:
        frames = {m.header.frame_id for _, _, m in got[f"/{sonar.topic}"]}
        assert frames == {sonar.frame_id}
    assert {m.header.frame_id for _, _, m in got["/sim/odom"]} == {"odom"}


@pytest.mark.parametrize("topics", [["sonar/front"], ["sonar/front", "clock"]])
def test_messages_taken_in_batches_keep_the_time_they_were_received(ros_context, executor, spin_until, tmp_path,
                                                                    topics):
    # On sim time a message is logged at the /clock time in effect when it arrived, not when its batch was taken
    # (TAKE_PERIOD later: several ticks of a sim 8x faster than the wall). The ideal sim stamps each Range with its
    # tick and publishes /clock first, so each front reading's log time is its own stamp; with /clock not recorded
    # the recorder reads it all the same. On the wall clock, a message's log time is when it was received.
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=8.0),
                                                            Parameter("profile", value="ideal")])
    wall = Node("recorder_wall", context=ros_context)
    sim_time = Node("recorder_sim", context=ros_context)
    on_wall, on_sim = McapRecording(tmp_path / "wall.mcap"), McapRecording(tmp_path / "sim.mcap")
    recorders = [TopicRecorder(wall, on_wall, topics=["sonar/front"]),
                 TopicRecorder(sim_time, on_sim, topics=topics, use_sim_time=True)]
    for n in (sim, wall, sim_time):
        executor.add_node(n)
    assert spin_until(lambda: all(r.topics for r in recorders) and sim.count_subscribers("sonar/front") == 2,
                      timeout=20.0)
    start_ns = time.time_ns()
    assert spin_until(lambda: on_sim.counts[on_sim.channels["/sonar/front"]] >= 20, timeout=20.0)
    for recording in (on_wall, on_sim):
        recording.close()
    assert recorders[1].topics == sorted(resolve_topic(t) for t in topics)
    fronts = read_back(tmp_path / "sim.mcap")["/sonar/front"][-15:]
    assert [log_time for log_time, _, _ in fronts] == [stamp_ns(m) for _, _, m in fronts]
    with mcap_reader(tmp_path / "wall.mcap") as reader:
        times = [(m.publish_time, m.log_time) for _, _, m in reader.iter_messages()][-15:]
    assert all(start_ns - 10**9 < published <= received < time.time_ns() for published, received in times)
    # Received within a millisecond or so of publishing; taken, on average, TAKE_PERIOD / 2 later.
    assert statistics.median(received - published for published, received in times) < TAKE_PERIOD / 5 * 1e9


def test_qpicar_record_stops_on_sigint_with_a_complete_file(ros_context, executor, spin_until, tmp_path):
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=8.0),
                                                            Parameter("profile", value="ideal")])  # tick stamps
    executor.add_node(sim)
    path = tmp_path / "cli.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "qpicar_ros.cli", "record", "sonar/front", "clock", "-o", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy())
    try:
        assert spin_until(lambda: sim.count_subscribers("sonar/front") == 1, timeout=30.0), "the recorder never came"
        ticks = sim.ticks
        assert spin_until(lambda: sim.ticks >= ticks + 12, timeout=10.0)
        proc.send_signal(signal.SIGINT)
        assert spin_until(lambda: proc.poll() is not None, timeout=20.0)
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate()[0]
    assert proc.returncode == 0, out
    got = read_back(path)
    assert {topic for topic, _, _ in got["_connections"]} == {"/sonar/front", "/clock"}
    stamps = [stamp_ns(m) for _, _, m in got["/sonar/front"]]
    period_ns = round(sim.world.config.control_period * 1e9)
    assert len(stamps) >= 10 and all(b - a == period_ns for a, b in zip(stamps, stamps[1:], strict=False))
    assert f"{path}: {len(stamps) + len(got['/clock'])} messages on 2 topics" in out
    assert list(tmp_path.iterdir()) == [path]


def test_recorder_node_writes_its_file_when_destroyed(ros_context, executor, spin_until, tmp_path):
    from qpicar_ros.recording.recorder_node import RecorderNode

    path = tmp_path / "node.mcap"
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=8.0)])
    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter("output", value=str(path)), Parameter("topics", value=["sonar/rear", "sim/odom"])])
    for n in (sim, recorder):
        executor.add_node(n)
    channels = recorder.recording.channels
    assert spin_until(lambda: "/sonar/rear" in channels and recorder.recording.counts[channels["/sonar/rear"]] >= 5
                      and "/sim/odom" in channels, timeout=20.0)
    assert not path.exists()
    # Its /diagnostics say what it records, with the count so far (issue 13: every node publishes them).
    statuses = []
    watcher = Node("diag_watcher", context=ros_context)
    watcher.create_subscription(DiagnosticArray, "/diagnostics",
                                lambda m: statuses.extend(s for s in m.status if s.name == "recorder: recording"), 10)
    executor.add_node(watcher)
    assert spin_until(lambda: statuses, timeout=10.0)
    values = {v.key: v.value for v in statuses[-1].values}
    assert str(path) in statuses[-1].message and int(values["messages"]) > 0
    assert statuses[-1].level == DiagnosticStatus.OK and values["lost"] == values["queue_full"] == "0"
    executor.remove_node(recorder)
    recorder.destroy_node()
    got = read_back(path)
    assert {topic for topic, _, _ in got["_connections"]} == {"/sonar/rear", "/sim/odom"}
    assert len(got["/sonar/rear"]) >= 5 and {m.header.frame_id for _, _, m in got["/sonar/rear"]} == {"sonar_rear_link"}


@pytest.mark.parametrize("hold", [True, False])
def test_a_held_lockstep_sim_is_recorded_from_tick_0(ros_context, executor, spin_until, tmp_path, hold):
    # Without the hold, tick 0 goes out at start-up before the recorder subscribes, and the silent commander's
    # timeout ticks run on meanwhile: the recording misses the first ticks (what record:=true used to do).
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter("mode", value="lockstep"), Parameter("lockstep_timeout", value=0.02),
        Parameter("hold_for_recorder", value=hold), Parameter("hold_timeout", value=30.0)])
    executor.add_node(sim)
    assert spin_until(lambda: hold or sim.ticks >= 10, timeout=10.0)  # the recorder comes up late, as it does
    node = Node("recorder", context=ros_context)
    recording = McapRecording(tmp_path / "run.mcap")
    TopicRecorder(node, recording, topics=None)
    executor.add_node(node)
    assert spin_until(lambda: "/clock" in recording.channels and recording.counts[recording.channels["/clock"]] >= 5,
                      timeout=20.0)
    recording.close()
    clocks = [stamp_ns(m) for _, _, m in read_back(tmp_path / "run.mcap")["/clock"]]
    assert (clocks[0] == 0) == hold, clocks[:3]


def test_launch_with_record_true_adds_the_recorder_node(capsys, tmp_path):
    out = tmp_path / "graph.mcap"
    assert qpicar(["launch", "--dry-run", "sim", "record:=true", f"recorder.output:={out}"]) == 0
    printed = capsys.readouterr().out
    assert "recorder --ros-args -r __node:=recorder" in printed and f"output: {out}" in printed
    assert "hold_for_recorder: true" in printed  # the lockstep sim holds tick 0 for it
    assert qpicar(["launch", "--dry-run", "sim", f"recorder.output:={out}"]) == 2  # no recorder in the graph
    assert qpicar(["launch", "--dry-run", "sim", "record:=false"]) == 0
    assert "recorder --ros-args" not in capsys.readouterr().out


@pytest.mark.parametrize("reliability", ["best_effort", "match"])
def test_a_recorder_that_falls_behind_counts_every_message_it_lost(ros_context, executor, spin_until, tmp_path,
                                                                   reliability):
    # The recorder stopped (SIGSTOP) while 3,000 messages go out: its middleware queue overflows and it gets
    # only what its writer still holds. The middleware's message-lost count names all the rest, best-effort or
    # reliable: every message sent is in the file or in the count, and the summary says which topic lost them.
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    node = Node("talker", context=ros_context)
    pub = node.create_publisher(String, "chatter", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    executor.add_node(node)
    path = tmp_path / "lost.mcap"
    proc = subprocess.Popen([sys.executable, "-m", "qpicar_ros.cli", "record", "chatter", "-o", str(path),
                             "--reliability", reliability], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sent = 0
    try:
        assert spin_until(lambda: pub.get_subscription_count() == 1, timeout=30.0), "the recorder never came"
        message = String(data="x" * 100)
        for burst, stopped in ((100, False), (3000, True), (100, False)):
            if stopped:
                proc.send_signal(signal.SIGSTOP)
            for _ in range(burst):
                pub.publish(message)
                sent += 1
            proc.send_signal(signal.SIGCONT)
            assert pub.wait_for_all_acked(Duration(seconds=10)) or reliability == "best_effort"
            executor.spin_once(timeout_sec=0.5)  # one more turn before the next burst (best-effort: nothing to wait on)
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=20)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    recorded = read_back(path)["_connections"][0][2]
    lost = int(re.search(r"/chatter (\d+) lost", out).group(1))
    assert lost > 2000 and recorded + lost == sent, out
