"""A probe of the live graph: a hidden node, spinning a while, the topics' types and the QoS to subscribe with.

    with probe_node("echo") as (node, executor):   # a node of its own context, as ros2cli's daemon-less nodes
        spin_for(executor, 2.0)                      # discovery
        qos = subscriber_qos(node, resolve_topic("state"))

`qpicar topics`, `qpicar echo`, `qpicar record` and the recorder node (recording/subscriber.py) share these.
"""
import importlib
import os
import time
from contextlib import contextmanager

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


@contextmanager
def probe_node(kind: str, executor_class=None):
    """A hidden node on a private context (like ros2cli's daemon-less nodes), and its executor
    (a SingleThreadedExecutor unless `executor_class` is given)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node(
        f"_qpicar_{kind}_{os.getpid()}", context=context, enable_rosout=False, start_parameter_services=False
    )
    executor = (executor_class or SingleThreadedExecutor)(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def spin_for(executor, seconds: float, until=None) -> bool:
    """Spin `executor` for `seconds` or until `until()` holds; returns whether it held."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if until is not None and until():
            return True
        executor.spin_once(timeout_sec=0.05)
    return until is not None and until()


def topic_types(node) -> dict[str, list[str]]:
    return dict(node.get_topic_names_and_types())


def resolve_topic(name: str) -> str:
    """A relative name (as in msg_notes/topics.md) resolves against the root namespace, as ros2 topic does."""
    return name if name.startswith("/") else "/" + name


def message_class(type_name: str):
    """'sensor_msgs/msg/Range' -> sensor_msgs.msg.Range."""
    package, _, message = type_name.replace("/msg/", "/").partition("/")
    if not package or not message:
        raise ValueError(f"not a message type: {type_name!r}")
    return getattr(importlib.import_module(f"{package}.msg"), message)


def subscriber_qos(node, topic: str) -> QoSProfile:
    """Match the publishers, as ros2 topic echo does: reliable / transient local only if all of them offer it."""
    infos = [i for i in node.get_publishers_info_by_topic(topic) if i.node_name != node.get_name()]
    reliable = infos and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    return QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def endpoint_count(infos, node) -> int:
    return sum(1 for i in infos if i.node_name != node.get_name())
