"""`qpicar report --recording`: a run written to MCAP the way the recorder writes it, read back into a path, its
crashes and the arena, and drawn."""
import math

import pytest
from nav_msgs.msg import Odometry
from PIL import Image
from rclpy.serialization import serialize_message
from visualization_msgs.msg import MarkerArray

from qpicar_ros.cli.main import main as qpicar
from qpicar_ros.recording.writer import McapRecording
from qpicar_ros.ros.messages import CrashEvent, encode_record
from qpicar_ros.ros.msgdefs import full_definition
from sim_bridge.markers import scene_markers
from sim_bridge.reports.recording_reader import read_run
from sim_bridge.visualisation import to_marker
from sim_bridge.world import WorldConfig

CONFIG = WorldConfig(circle_obstacles=((0.3, 0.3, 0.05),), segment_obstacles=((-0.4, 0.0, -0.4, 0.3),))
PERIOD = 0.25


def odometry(t: float, x: float, y: float, yaw: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(round(t * 1e9), 1_000_000_000)
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def write_run(path, namespace=""):
    """40 ticks straight along x at 0.1 m/s from (-0.2, 0.1), a crash at tick 30, the sim's scene markers."""
    with McapRecording(path) as rec:
        channels = {t: rec.add_topic(f"{namespace}/{t}", type_name, full_definition(type_name)) for t, type_name in (
            ("sim/odom", "nav_msgs/msg/Odometry"), ("crash", "std_msgs/msg/Float64MultiArray"),
            ("sim/markers", "visualization_msgs/msg/MarkerArray"))}
        markers = MarkerArray(markers=[to_marker(s) for s in scene_markers(CONFIG)])
        rec.write(channels["sim/markers"], serialize_message(markers), 1)
        for k in range(40):
            t = k * PERIOD
            rec.write(channels["sim/odom"], serialize_message(odometry(t, -0.2 + 0.1 * t, 0.1, 0.0)), 10 + k)
            if k == 30:
                crash = encode_record(CrashEvent(episode=1, crash_time=t, duration=t))
                rec.write(channels["crash"], serialize_message(crash), 10 + k)


def test_a_recorded_run_gives_its_path_crashes_and_arena(tmp_path):
    write_run(tmp_path / "run.mcap", namespace="/car1")
    run = read_run(tmp_path / "run.mcap")
    assert len(run.poses) == 40
    assert run.poses[3] == pytest.approx((0.75, -0.2 + 0.075, 0.1, 0.0))
    assert run.crashes == [pytest.approx((7.5, -0.2 + 0.75, 0.1))]
    assert run.distance == pytest.approx(0.1 * 39 * PERIOD)
    assert run.arena.radius == pytest.approx(CONFIG.arena_radius)
    ((cx, cy, r),) = run.arena.circles
    assert (cx, cy, r) == pytest.approx((0.3, 0.3, 0.05), abs=1e-3)
    assert [pytest.approx(s) for s in run.arena.segments] == [(-0.4, 0.0, -0.4, 0.3)]


def test_report_writes_the_trajectory_figure_of_a_recording(tmp_path, capsys):
    write_run(tmp_path / "run.mcap")
    assert qpicar(["report", "--recording", str(tmp_path / "run.mcap"), "--plot", str(tmp_path / "fig")]) == 0
    out = capsys.readouterr().out
    assert "40 poses over 9.8 s, 1.0 m driven, 1 crashes" in out
    with Image.open(tmp_path / "fig" / "trajectory_run.png") as image:
        assert image.format == "PNG"
    # Again: the figure exists and is kept; a file that is no recording is an error, not a traceback.
    assert qpicar(["report", "--recording", str(tmp_path / "run.mcap"), "--plot", str(tmp_path / "fig")]) == 1
    (tmp_path / "bad.mcap").write_bytes(b"not mcap")
    assert qpicar(["report", "--recording", str(tmp_path / "bad.mcap")]) == 1
    assert "not a complete MCAP recording" in capsys.readouterr().err
