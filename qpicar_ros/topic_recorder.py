"""Live topics into an McapRecording: raw CDR subscriptions on an rclpy node (the thin ROS side of recording).

    recorder = TopicRecorder(node, recording, topics=None)   # None: every topic, as `ros2 bag record -a`
    ... spin the node's executor; recorder.discover() runs on a 0.1 s wall timer and picks up new topics ...

Messages arrive as the serialized bytes rclpy received (subscription raw=True): nothing is decoded or
re-encoded, which keeps recording cheap. Each topic is subscribed once a publisher of it exists, with the
QoS the publishers offer (reliable / transient local only if all of them offer it, as rosbag2 does) and a
deep queue, so a burst in a lockstep graph waits for the recorder instead of being dropped.
"""
import time

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration

from qpicar_ros.commands.topics import message_class, resolve_topic, subscriber_qos
from qpicar_ros.msgdefs import DefinitionNotFound, full_definition
from qpicar_ros.recording import McapRecording

QUEUE_DEPTH = 1000
DISCOVERY_PERIOD = 0.1  # wall s between looks for new topics


class TopicRecorder:
    def __init__(self, node, recording: McapRecording, topics=None, use_sim_time: bool = False,
                 include_hidden: bool = False):
        self.node = node
        self.recording = recording
        self.wanted = None if topics is None else {resolve_topic(t) for t in topics}
        self.include_hidden = include_hidden
        self.skipped: dict[str, str] = {}  # topic -> why it is not recorded
        self._subscriptions = {}
        clock = node.get_clock()
        # Log time as rosbag2 stamps it: when the message was received, by the wall clock or by /clock.
        self._now = (lambda: clock.now().nanoseconds) if use_sim_time else time.time_ns
        self.timer = node.create_timer(DISCOVERY_PERIOD, self.discover, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    @property
    def topics(self) -> list[str]:
        return sorted(self._subscriptions)

    def discover(self) -> None:
        for topic, type_names in self.node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self.skipped or not self._wants(topic):
                continue
            publishers = [i for i in self.node.get_publishers_info_by_topic(topic)
                          if i.node_name != self.node.get_name()]
            if not publishers:
                continue  # only subscribers so far: subscribe when a publisher shows its QoS
            self._subscribe(topic, type_names, publishers)

    def _wants(self, topic: str) -> bool:
        if self.wanted is not None:
            return topic in self.wanted
        return self.include_hidden or not any(part.startswith("_") for part in topic.split("/"))

    def _subscribe(self, topic: str, type_names, publishers) -> None:
        if len(type_names) != 1:
            return self._skip(topic, f"published with several types ({', '.join(type_names)})")
        type_name = type_names[0]
        try:
            cls = message_class(type_name)
            definition = full_definition(type_name)
        except (ImportError, AttributeError, ValueError, DefinitionNotFound) as err:
            return self._skip(topic, f"type {type_name} not available here ({err})")
        qos = subscriber_qos(self.node, topic)
        qos.depth = QUEUE_DEPTH
        channel = self.recording.add_topic(topic, type_name, definition, offered_qos_yaml(publishers))
        write, now = self.recording.write, self._now
        self._subscriptions[topic] = self.node.create_subscription(
            cls, topic, lambda data: write(channel, data, now()), qos, raw=True)
        self.node.get_logger().info(f"recording {topic} [{type_name}]")

    def _skip(self, topic: str, why: str) -> None:
        self.skipped[topic] = why
        self.node.get_logger().warning(f"not recording {topic}: {why}")


def offered_qos_yaml(publishers) -> str:
    """The publishers' QoS as rosbag2 stores it in a channel's `offered_qos_profiles` (a YAML list).

    Policies as the rmw enum's integers: rosbag2 reads a bare .mcap file (no metadata.yaml) as a version-2 bag,
    and version 2 expects integers, not the policy names of version 9.
    """
    entries = []
    for info in publishers:
        q = info.qos_profile
        entries.append("\n".join((
            f"- history: {int(q.history)}",
            f"  depth: {q.depth}",
            f"  reliability: {int(q.reliability)}",
            f"  durability: {int(q.durability)}",
            _duration_yaml("deadline", q.deadline),
            _duration_yaml("lifespan", q.lifespan),
            f"  liveliness: {int(q.liveliness)}",
            _duration_yaml("liveliness_lease_duration", q.liveliness_lease_duration),
            f"  avoid_ros_namespace_conventions: {str(bool(q.avoid_ros_namespace_conventions)).lower()}",
        )))
    return "\n".join(entries)


def _duration_yaml(name: str, duration: Duration) -> str:
    sec, nsec = divmod(duration.nanoseconds, 10**9)  # infinite (2**63 - 1 ns) gives rosbag2's 9223372036, 854775807
    return f"  {name}:\n    sec: {sec}\n    nsec: {nsec}"
