"""`qpicar record [TOPICS...] -o FILE.mcap [--duration S]`: live topics to MCAP, like `ros2 bag record -s mcap`.

Without TOPICS every topic is recorded, including those that appear later (`ros2 bag record -a`). The
file is ROS 2 MCAP (cdr messages, ros2msg schemas): `ros2 bag info FILE.mcap`, `ros2 bag play FILE.mcap`,
Foxglove and `qpicar report --recording FILE.mcap` read it. Ctrl-C, SIGTERM or --duration end the recording
with its index and summary written; until then it grows under a hidden temporary name beside FILE.
"""
import argparse
import math
import signal
import sys
import threading
import time

from rclpy.executors import ExternalShutdownException

from qpicar_ros.core.node_params import RELIABILITIES
from qpicar_ros.recording.subscriber import TopicRecorder, losses
from qpicar_ros.recording.writer import COMPRESSIONS, McapRecording
from qpicar_ros.ros.topic_probe import probe_node, resolve_topic


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "record", help="record live topics to an MCAP file (ros2 bag's format)", description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit codes: 0 recorded (the summary lists what); 1 the output exists or cannot be written",
    )
    p.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (default: all)")
    p.add_argument("-o", "--output", required=True, metavar="FILE.mcap", help="the recording to write")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S wall seconds (default: Ctrl-C)")
    p.add_argument("--overwrite", action="store_true", help="replace FILE if it exists")
    p.add_argument("--use-sim-time", action="store_true", help="log times from /clock instead of the wall clock")
    p.add_argument("--compression", choices=sorted(COMPRESSIONS), default="zstd", help="chunk compression")
    p.add_argument("--include-hidden", action="store_true", help="with no TOPIC: also hidden topics (_name)")
    p.add_argument("--reliability", choices=RELIABILITIES, default=RELIABILITIES[0],
                   help="match (default): the publishers' reliability, as ros2 bag record; best_effort: best-effort "
                        "subscriptions to volatile topics (latched ones reliable), a little cheaper for the graph")
    p.set_defaults(func=run)


def run(args) -> int:
    try:
        recording = McapRecording(args.output, overwrite=args.overwrite, compression=args.compression)
    except OSError as err:
        print(f"qpicar record: {err}", file=sys.stderr)
        return 1
    try:
        with recording:  # closed (index, summary, final name) however the loop below ends
            recorder = record(recording, args)
    except FileExistsError as err:
        print(f"qpicar record: {err}", file=sys.stderr)
        return 1
    print(summary(recording, recorder, args.topics))
    return 0


def record(recording: McapRecording, args) -> TopicRecorder:
    """Spin a recorder until the duration ends or Ctrl-C / SIGTERM; returns it (what it recorded, skipped, lost).

    Ctrl-C and SIGTERM only set a flag (installed before rclpy's handlers, which chain to it): a KeyboardInterrupt
    raised inside a subscription callback could stop the MCAP writer in the middle of a record and corrupt the
    chunk being written (seen in CI: a message record cut short)."""
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return _spin_recorder(recording, args, stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _spin_recorder(recording: McapRecording, args, stop: threading.Event) -> TopicRecorder:
    with probe_node("record") as (node, executor):
        recorder = TopicRecorder(node, recording, args.topics or None, use_sim_time=args.use_sim_time,
                                 include_hidden=args.include_hidden, reliability=args.reliability)
        print(f"qpicar record: recording {', '.join(args.topics) or 'all topics'} to {args.output}; Ctrl-C stops",
              file=sys.stderr, flush=True)
        deadline = math.inf if args.duration is None else time.monotonic() + args.duration
        try:
            while not stop.is_set() and (left := deadline - time.monotonic()) > 0:
                executor.spin_once(timeout_sec=min(0.05, left))
        except ExternalShutdownException:  # rclpy's own handler shut the context down: between callbacks
            pass
        recorder.take()  # what arrived since the last batch
        return recorder


def summary(recording: McapRecording, recorder: TopicRecorder, wanted) -> str:
    recorded, skipped = recorder.topics, recorder.skipped
    lines = [f"{recording.path}: {recording.message_count} messages on {len(recorded)} topics; {losses(recorder)}"]
    for topic in recorded:
        lines.append(f"  {topic:<30} [{recording.types[topic]}]  {recording.counts[recording.channels[topic]]}")
    for topic, why in sorted(skipped.items()):
        lines.append(f"  {topic:<30} not recorded: {why}")
    missing = sorted({resolve_topic(t) for t in wanted} - set(recorded) - set(skipped))
    for topic in missing:
        lines.append(f"  {topic:<30} not recorded: no publisher seen")
    return "\n".join(lines)
