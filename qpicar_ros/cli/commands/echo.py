"""`qpicar echo <topic> [--once] [--csv]`: print a topic's messages like `ros2 topic echo`.

The message type is discovered from the graph. The default output is the
YAML layout of `ros2 topic echo` (one document per message, `---` after
each); --csv prints a header row of flattened field names (header.stamp.sec,
data.0, ...) and then one row per message, for plotting.
"""
import argparse
import array
import csv
import sys

import yaml
from rclpy.executors import ExternalShutdownException

from qpicar_ros.ros.topic_probe import (
    message_class,
    probe_node,
    resolve_topic,
    spin_for,
    subscriber_qos,
    topic_types,
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "echo", help="print the messages of a topic (like ros2 topic echo)", description=__doc__,
        epilog="exit codes: 0 done (--once, or Ctrl-C); 1 topic not found or its type not importable",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("topic", help="topic name, e.g. sonar/front or /sonar/front")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--csv", action="store_true", help="header row, then one CSV row per message")
    p.add_argument("--wait", type=float, default=5.0, metavar="S",
                   help="seconds to wait for the topic to appear in the graph (default 5)")
    p.set_defaults(func=run)


# -- formatting (what rosidl_runtime_py.message_to_yaml / _csv do) ---------
def to_plain(value):
    """A message (or field value) as plain dicts, lists and scalars, in field order."""
    if hasattr(value, "get_fields_and_field_types"):
        return {name: to_plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, bytes):
        return list(value)
    if isinstance(value, (list, tuple, array.array)):
        return [to_plain(v) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays (fixed-size fields) and numpy scalars
        return to_plain(value.tolist())
    return value


def to_yaml(msg) -> str:
    return yaml.safe_dump(to_plain(msg), sort_keys=False, default_flow_style=False, allow_unicode=True, width=1 << 30)


def flatten(plain, prefix: str = "") -> list[tuple[str, object]]:
    """Nested fields -> [(dotted name, value)]; list elements are numbered (data.0, data.1, ...)."""
    items = plain.items() if isinstance(plain, dict) else enumerate(plain) if isinstance(plain, list) else None
    if items is None:
        return [(prefix, plain)]
    out = []
    for key, value in items:
        out += flatten(value, f"{prefix}.{key}" if prefix else str(key))
    return out


# -- the command -------------------------------------------------------
def run(args) -> int:
    topic = resolve_topic(args.topic)
    with probe_node("echo") as (node, executor):
        if not spin_for(executor, args.wait, until=lambda: topic in topic_types(node)):
            known = ", ".join(sorted(topic_types(node))) or "none"
            print(f"qpicar echo: topic {topic} does not exist (not seen within {args.wait:g} s); "
                  f"topics: {known}", file=sys.stderr)
            return 1
        type_name = topic_types(node)[topic][0]
        try:
            cls = message_class(type_name)
        except (ImportError, AttributeError, ValueError) as e:
            print(f"qpicar echo: cannot load message type {type_name} of {topic}: {e}", file=sys.stderr)
            return 1
        printer = _CsvPrinter() if args.csv else _yaml_print
        received = []

        def on_message(msg):
            printer(msg)
            received.append(True)

        node.create_subscription(cls, topic, on_message, subscriber_qos(node, topic))
        try:
            while not (args.once and received):
                executor.spin_once(timeout_sec=0.1)
        except (KeyboardInterrupt, ExternalShutdownException):  # Ctrl-C, directly or via rclpy's handler
            pass
    return 0


def _yaml_print(msg) -> None:
    sys.stdout.write(to_yaml(msg) + "---\n")
    sys.stdout.flush()


class _CsvPrinter:
    def __init__(self):
        self.writer = csv.writer(sys.stdout, lineterminator="\n")
        self.header = None

    def __call__(self, msg) -> None:
        row = flatten(to_plain(msg))
        if self.header is None:
            self.header = [name for name, _ in row]
            self.writer.writerow(self.header)
        self.writer.writerow([value for _, value in row])
        sys.stdout.flush()
