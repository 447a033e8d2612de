"""`qpicar topics`: every topic with its type, publisher and subscriber counts and measured rate.

Like `ros2 topic list -t` plus `ros2 topic hz` on each topic: after a
discovery wait it subscribes to every topic (raw bytes, no decoding) for
--duration seconds and reports the mean rate of the messages that arrived.
"""
import argparse
import sys
import time

from qpicar_ros.ros.topic_probe import endpoint_count, message_class, probe_node, spin_for, subscriber_qos, topic_types


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "topics", help="list topics with types, publishers and rates", description=__doc__,
        epilog="columns: topic, [type], publishers, subscribers (this probe not counted), mean rate\n"
               "exit codes: 0 listed; 1 no topic found in this ROS_DOMAIN_ID",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--wait", type=float, default=2.0, metavar="S", help="discovery wait in seconds (default 2)")
    p.add_argument("--duration", type=float, default=2.0, metavar="S",
                   help="seconds to measure rates over (default 2; 0 = no rates)")
    p.set_defaults(func=run)


class RateMeter:
    """Arrival times of one topic's messages -> mean rate (Hz), as ros2 topic hz computes it."""

    def __init__(self):
        self.first = self.last = None
        self.count = 0

    def __call__(self, _msg) -> None:
        now = time.monotonic()
        self.first = now if self.first is None else self.first
        self.last = now
        self.count += 1

    @property
    def rate(self) -> float | None:
        return (self.count - 1) / (self.last - self.first) if self.count >= 2 and self.last > self.first else None


def run(args) -> int:
    with probe_node("topics") as (node, executor):
        spin_for(executor, args.wait)
        types = topic_types(node)
        meters = {}
        if args.duration > 0:
            for topic, type_names in types.items():
                try:
                    cls = message_class(type_names[0])
                except (ImportError, AttributeError, ValueError):
                    continue  # a type this machine does not have: listed without a rate
                meters[topic] = RateMeter()
                node.create_subscription(cls, topic, meters[topic], subscriber_qos(node, topic), raw=True)
            spin_for(executor, args.duration)
        # Counted last, after the longest discovery time; our own probe's endpoints are left out.
        counts = {
            t: (endpoint_count(node.get_publishers_info_by_topic(t), node),
                endpoint_count(node.get_subscriptions_info_by_topic(t), node))
            for t in types
        }
    types = {t: v for t, v in types.items() if any(counts[t])}  # drop topics only our probe has
    if not types:
        print("qpicar topics: no topics found (is a node running in this ROS_DOMAIN_ID?)", file=sys.stderr)
        return 1
    width = max(len(t) for t in types)
    type_width = max(len(", ".join(v)) for v in types.values()) + 2
    for topic in sorted(types):
        pubs, subs = counts[topic]
        meter = meters.get(topic)
        rate = "" if args.duration <= 0 else "-" if meter is None or meter.rate is None else f"{meter.rate:.1f} Hz"
        type_text = "[" + ", ".join(types[topic]) + "]"
        print(f"{topic:<{width}}  {type_text:<{type_width}}  {pubs} pub  {subs} sub  {rate}".rstrip())
    return 0
