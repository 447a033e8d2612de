"""Live topics into an McapRecording: raw CDR subscriptions on an rclpy node (the thin ROS side of recording).

    recorder = TopicRecorder(node, recording, topics=None)   # None: every topic, as `ros2 bag record -a`
    ... spin the node's executor: a 0.1 s wall timer takes what arrived and picks up new topics ...
    recorder.take()                                           # the rest, before recording.close()

Messages arrive as the serialized bytes rclpy received (subscription raw=True): nothing is decoded or
re-encoded. They are taken in batches, every TAKE_PERIOD, not one executor callback each: a Python executor
woken per message cost the recorder as much CPU per tick as a node of the training graph (2.2 ms per lockstep
tick of ~12 messages), CPU the graph itself needs on a small machine; taken in batches, one wake-up serves
dozens. Each message is logged at the time it was received and published (the middleware's receive and source
timestamps, as rosbag2 writes them), not at the time it was taken. Each topic is subscribed once a publisher of
it exists, with the QoS the publishers offer (reliable / transient local only if all of them offer it, as
rosbag2 does) and a deep queue (QUEUE_DEPTH messages a topic: seconds of a lockstep graph between two takes).

Reliability (RELIABILITIES): `match` (the default) is the publishers', as above. `best_effort` subscribes
best-effort to every volatile topic (latched ones stay reliable: a late joiner gets a latched message only over
the reliable protocol). On one machine a reliable reader that falls behind gets little more: what its writers'
histories (10 messages here) no longer hold is gone either way (scratch probe, 3,400 messages, the reader
stopped for 3,000: 2,490 lost best-effort, 2,489 reliable); best-effort spares the acknowledgements, ~6 % of
the recorder's CPU in the training graph (README, "Benchmarks"). Either way nothing is lost unseen: the
middleware's message-lost status counts each message a writer sent that the recorder never got (`lost`), and a
take that finds a topic's queue full counts it in `queue_full` (older messages may have gone without a count).
"""

from rclpy.callback_groups import CallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import QoSSubscriptionEventType, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock as ClockMsg

from qpicar_ros.core.node_params import RELIABILITIES
from qpicar_ros.recording.writer import McapRecording
from qpicar_ros.ros.msgdefs import DefinitionNotFound, full_definition
from qpicar_ros.ros.topic_probe import message_class, resolve_topic, subscriber_qos

QUEUE_DEPTH = 1000
# Wall s between batches, each also a look for new topics. One timer, woken 10 times a second: each wake-up of
# rclpy's executor costs ~0.5 ms here, so an idle recorder woken ~31 times a second (a take every 0.05 s,
# discovery every 0.1 s) used 17 ms of CPU a second, a fifth of what it used recording the training graph.
TAKE_PERIOD = 0.1
CLOCK_TOPIC = "/clock"


class TakenInBatches(CallbackGroup):
    """The recorder's subscriptions: the executor neither waits on them nor runs them; TopicRecorder.take does."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


class SimTimeAtReceipt:
    """use_sim_time: the ROS time a node's clock read when a message was received, the newest /clock received at
    or before it (0 before the first), as rosbag2 stamps a message received on sim time."""

    def __init__(self):
        self.now_ns = 0

    def clock_received(self, data: bytes) -> None:
        clock = deserialize_message(data, ClockMsg).clock
        self.now_ns = clock.sec * 1_000_000_000 + clock.nanosec


class TopicRecorder:
    def __init__(self, node, recording: McapRecording, topics=None, use_sim_time: bool = False,
                 include_hidden: bool = False, reliability: str = RELIABILITIES[0]):
        if reliability not in RELIABILITIES:
            raise ValueError(f"reliability {reliability!r} is not one of {', '.join(RELIABILITIES)}")
        self.node = node
        self.reliability = reliability
        self.recording = recording
        self.wanted = None if topics is None else {resolve_topic(t) for t in topics}
        self.include_hidden = include_hidden
        self.skipped: dict[str, str] = {}  # topic -> why it is not recorded
        self.lost: dict[str, int] = {}  # topic -> messages its writers sent that never arrived (middleware events)
        self.queue_full: dict[str, int] = {}  # topic -> takes that found its queue full (older ones dropped unseen)
        self._subscriptions: dict[str, Subscribed] = {}
        self._group = TakenInBatches()
        self._sim_time = SimTimeAtReceipt() if use_sim_time else None
        if use_sim_time and not self._wants(CLOCK_TOPIC):
            self._subscriptions[CLOCK_TOPIC] = Subscribed(node, ClockMsg, CLOCK_TOPIC, QUEUE_DEPTH, self._group, None)
        self.timer = node.create_timer(TAKE_PERIOD, self._take_and_discover,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    @property
    def topics(self) -> list[str]:
        return sorted(t for t, subscribed in self._subscriptions.items() if subscribed.channel is not None)

    def _take_and_discover(self) -> None:
        self.take()
        self.discover()

    def take(self) -> int:
        """Write every message received since the last take, in the order received; returns how many."""
        batch: list[tuple[int, int, bool, int | None, bytes]] = []  # (received, published, clock, channel, data)
        for topic, subscribed in self._subscriptions.items():
            taken = subscribed.take_into(batch, topic == CLOCK_TOPIC)
            self._count_losses(topic, subscribed, taken)
        batch.sort(key=lambda message: message[0])
        write, sim_time = self.recording.write, self._sim_time
        for received_ns, published_ns, clock, channel, data in batch:
            if sim_time is not None:  # log time: the /clock time of the moment it was received
                if clock:
                    sim_time.clock_received(data)
                received_ns = sim_time.now_ns
            if channel is not None:
                write(channel, data, received_ns, published_ns)
        return len(batch)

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
        if self.reliability == "best_effort" and qos.durability == DurabilityPolicy.VOLATILE:
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        channel = self.recording.add_topic(topic, type_name, definition, offered_qos_yaml(publishers))
        self._subscriptions[topic] = Subscribed(self.node, cls, topic, qos, self._group, channel)
        self.node.get_logger().info(f"recording {topic} [{type_name}, {qos.reliability.name.lower()}]")

    def _count_losses(self, topic: str, subscribed: "Subscribed", taken: int) -> None:
        if taken >= QUEUE_DEPTH:
            self.queue_full[topic] = self.queue_full.get(topic, 0) + 1
            self.node.get_logger().warning(f"{topic}: the queue was full ({QUEUE_DEPTH}); messages may be lost",
                                           throttle_duration_sec=5.0)
        if lost := subscribed.lost_since_last():
            self.lost[topic] = self.lost.get(topic, 0) + lost
            self.node.get_logger().warning(f"{topic}: {lost} messages lost (the recorder fell behind)",
                                           throttle_duration_sec=5.0)

    def _skip(self, topic: str, why: str) -> None:
        self.skipped[topic] = why
        self.node.get_logger().warning(f"not recording {topic}: {why}")


class Subscribed:
    """One topic's raw subscription (in TakenInBatches), its channel in the recording (None: /clock, read for the
    sim time only) and its message-lost status. The status is read at each take, not waited on: event handlers in
    the executor's wait set made each of its wake-ups ~15 us a topic dearer (scratch probe: 19 topics, 0.57 ->
    0.85 ms a spin). It is rclpy's own handler, so it goes with the subscription when the node is destroyed."""

    def __init__(self, node, msg_type, topic: str, qos, group: CallbackGroup, channel):
        self.subscription = node.create_subscription(
            msg_type, topic, lambda _: None, qos, raw=True, callback_group=group,
            event_callbacks=SubscriptionEventCallbacks(message_lost=lambda _: None))
        self.channel = channel
        self._lost = next(h for h in self.subscription.event_handlers
                          if h.event_type == QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST)

    def take_into(self, batch: list, clock: bool) -> int:
        """Append (received ns, published ns, clock, channel, data) for each message waiting; returns how many."""
        subscription, channel, before = self.subscription, self.channel, len(batch)
        with subscription.handle:
            # The take rclpy's executor and wait_for_message make; still valid after the context's shutdown.
            while (taken := subscription.handle.take_message(subscription.msg_type, subscription.raw)) is not None:
                data, info = taken
                batch.append((info["received_timestamp"], info["source_timestamp"], clock, channel, data))
        return len(batch) - before

    def lost_since_last(self) -> int:
        """Messages the middleware saw sent and never delivered since the last call (its sequence-number gaps)."""
        self._lost._ready_to_take_data = True  # what a wait set would set; the status is current without one
        status = self._lost.take_data()
        return status.total_count_change if status is not None else 0


def losses(recorder: TopicRecorder) -> str:
    """One line: what the recorder lost, per topic ("none lost" when nothing)."""
    parts = [f"{topic} {n} lost" for topic, n in sorted(recorder.lost.items())]
    parts += [f"{topic} queue full {n} times" for topic, n in sorted(recorder.queue_full.items())]
    return ", ".join(parts) or "none lost"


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
