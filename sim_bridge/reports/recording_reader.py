"""The car's run as a recording holds it: poses from sim/odom, crashes from crash, the arena from sim/markers.

    run = read_run("run.mcap")      # RecordedRun(poses=[(t, x, y, yaw)], crashes=[(t, x, y)], arena=Arena | None)

Reads an MCAP recording (`qpicar record`, or `ros2 bag record -s mcap`) with the mcap library, decoding by the
definitions stored in the file (mcap-ros2-support), so no ROS is needed. Times are the messages' stamps
(simulated seconds in the sim graph). A crash (`crash`, fields episode,crash_time,duration) is placed at
the last pose stamped at or before its crash_time. The arena is read back from the first `sim/markers`
array (the wall's radius, the pillars and walls); a recording without markers gives arena=None. Topics are
found under any namespace (`/car1/sim/odom`); a recording of two cars is refused, not mixed.
"""
import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from qpicar_ros.core.layout import CRASH_TOPIC, ODOM_TOPIC
from qpicar_ros.ros.messages import CrashEvent, decode_record
from sim_bridge.reports.trajectory_plots import Arena, drives

MARKERS_TOPIC = "sim/markers"  # as sim_bridge.visualisation publishes it
LINE_STRIP, LINE_LIST = 4, 5  # visualization_msgs/Marker types


class RecordingError(ValueError):
    pass


@dataclass
class RecordedRun:
    poses: list = field(default_factory=list)  # (t s, x m, y m, yaw rad), by stamp
    crashes: list = field(default_factory=list)  # (t s, x m, y m)
    arena: Arena | None = None

    @property
    def distance(self) -> float:
        """Metres driven: the path's length, without the jumps of resets."""
        return sum(math.dist(a[1:3], b[1:3]) for run in drives(self.poses) for a, b in zip(run, run[1:], strict=False))


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _topic(channels: set[str], relative: str, path) -> str | None:
    found = sorted(t for t in channels if t == "/" + relative or t.endswith("/" + relative))
    if len(found) > 1:
        raise RecordingError(f"{path}: several {relative} topics ({', '.join(found)}): one car per recording")
    return found[0] if found else None


def open_reader(f, path):
    """A decoding MCAP reader of the open file `f`, and the topics the recording holds; RecordingError if the
    recording is not complete."""
    try:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
    except McapError as err:
        raise RecordingError(f"{path}: not a complete MCAP recording ({err})") from err
    if summary is None:  # a recording killed before its end: the index and summary are missing
        raise RecordingError(f"{path}: not a complete MCAP recording (no summary)")
    return reader, {c.topic for c in summary.channels.values()}


def read_run(path) -> RecordedRun:
    path = Path(path)
    with open(path, "rb") as f:
        reader, channels = open_reader(f, path)
        odom = _topic(channels, ODOM_TOPIC, path)
        if odom is None:
            raise RecordingError(f"{path}: no {ODOM_TOPIC} recorded (topics: {', '.join(sorted(channels))})")
        crash, markers = _topic(channels, CRASH_TOPIC, path), _topic(channels, MARKERS_TOPIC, path)
        run, crash_times = RecordedRun(), []
        wanted = [t for t in (odom, crash, markers) if t]
        for _, channel, _, msg in reader.iter_decoded_messages(topics=wanted, log_time_order=True):
            if channel.topic == odom:
                p, q = msg.pose.pose.position, msg.pose.pose.orientation
                run.poses.append((_seconds(msg.header.stamp), p.x, p.y, 2.0 * math.atan2(q.z, q.w)))
            elif channel.topic == crash:
                crash_times.append(decode_record(CrashEvent, msg).crash_time)
            elif run.arena is None:
                run.arena = arena_from_markers(msg.markers)
    run.poses.sort()
    times = [p[0] for p in run.poses]
    for t in crash_times:
        k = bisect.bisect_right(times, t + 1e-6) - 1
        if k >= 0:
            run.crashes.append((t, run.poses[k][1], run.poses[k][2]))
    return run


def arena_from_markers(markers) -> Arena | None:
    """The arena the sim drew: the `arena` wall's radius, `obstacles` closed strips as pillars, lists as walls."""
    radius, circles, segments = None, [], []
    for m in markers:
        points = [(p.x, p.y) for p in m.points]
        if m.ns == "arena" and points:
            radius = sum(math.hypot(x, y) for x, y in points) / len(points)
        elif m.ns == "obstacles" and m.type == LINE_STRIP and len(points) > 2:
            ring = points[:-1]  # closed: the first point repeated
            cx, cy = sum(x for x, _ in ring) / len(ring), sum(y for _, y in ring) / len(ring)
            circles.append((cx, cy, sum(math.hypot(x - cx, y - cy) for x, y in ring) / len(ring)))
        elif m.ns == "obstacles" and m.type == LINE_LIST:
            segments += [(*a, *b) for a, b in zip(points[::2], points[1::2], strict=False)]
    return None if radius is None else Arena(radius, tuple(circles), tuple(segments))
