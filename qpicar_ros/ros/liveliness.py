"""Liveliness (issue 22): a peer process, or /clock, that stopped, heard on the wall clock within a lease.

A publisher whose process must be missed at once offers this lease, and a watcher
(LivelinessWatch) hears within it that the process is gone. DDS discovery alone drops a kill -9'd participant
only when its own lease ends (Fast DDS: 20 s, measured), and the graph (count_publishers) with it; a lease on
the writer is asserted by the DDS participant's own thread (AUTOMATIC), so a process that is alive but busy
(the agent training, a lockstep sim waiting for a command) keeps it, and only a process that stopped running
loses it. Measured on this machine: kill -9 of the publisher, liveliness lost 0.10-0.12 s later on both
executors; a subscriber must request a lease (any finite one at least the offered) to get the events at all.
"""
import copy
import time

from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

LIVELINESS_LEASE = 0.2  # s: within one control period (0.25 s)
GUID_PREFIX = 12  # bytes of an endpoint's GID naming its DDS participant (the rest: the endpoint in it)
LIVELINESS_CHECK_PERIOD = 0.1  # wall s between the checks of the nodes that watch a peer or /clock
# Wall s a live sim may leave /clock silent: a lockstep sim waits for a command up to its lockstep_timeout (0.5 s
# by default), then ticks with a zero one. A lost liveliness counts once /clock has been silent a lease beyond it.
LIVE_CLOCK_PAUSE = 0.5
CLOCK_TOPIC = "/clock"
CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # the sim's; every TimeSource matches it


def with_lease(qos: QoSProfile) -> QoSProfile:
    """`qos` offering (publisher) or requesting (subscription) liveliness with LIVELINESS_LEASE. A subscription
    that requests no lease still matches such a publisher (offered <= requested), so `ros2 topic echo` does."""
    leased = copy.copy(qos)
    leased.liveliness = LivelinessPolicy.AUTOMATIC
    leased.liveliness_lease_duration = Duration(seconds=LIVELINESS_LEASE)
    return leased


class LivelinessWatch:
    """Whether the publishers of `topic` (offering LIVELINESS_LEASE) are still running: `lost` once one stopped
    asserting its liveliness (a kill -9, a SIGSTOP) and none is alive; `on_change(lost)` at each change.

    Its own subscription, requesting the lease, only for the events: raw, so a message costs no deserialising.
    It is made by `poll()` (the node's wall timer) once a publisher offering the lease is there: a subscription
    requesting a lease is incompatible with a publisher offering none (a test's, `ros2 topic pub`), and both
    sides would log that. A publisher destroyed cleanly is only unmatched, not `lost`: the graph's publisher
    count says that.
    """

    def __init__(self, node, msg_type, topic: str, qos: QoSProfile, on_change=None):
        self.node, self.msg_type, self.topic, self.qos, self.on_change = node, msg_type, topic, qos, on_change
        self.subscription = None
        self.alive = 0
        self.lost = False
        self.losses = 0  # times a publisher stopped asserting its liveliness
        self.heard = time.monotonic()  # wall time of the last message (from poll's subscription on)
        self.lost_since = 0.0  # wall time `lost` last became true
        self._own: bytes | None = None  # this node's participant GUID prefix, once the graph lists it

    def poll(self) -> None:
        if self.subscription is not None:
            return
        lease_ns = LIVELINESS_LEASE * 1e9
        if self._own is None:  # a graph query per poll is enough (an agent without recovery polls for good)
            self._own = self._own_participant()
        # A publisher in this node's own DDS participant (nodes composed in one process: tests, one-process
        # graphs) shares its process, so it cannot die alone; and its lease was seen lost 0.2 s after matching.
        if any(info.qos_profile.liveliness_lease_duration.nanoseconds <= lease_ns
               and bytes(info.endpoint_gid)[:GUID_PREFIX] != self._own
               for info in self.node.get_publishers_info_by_topic(self.topic)):
            self.subscription = self.node.create_subscription(
                self.msg_type, self.topic, self._heard, with_lease(self.qos), raw=True,
                event_callbacks=SubscriptionEventCallbacks(liveliness=self._changed))

    def _own_participant(self) -> bytes | None:
        """The GUID prefix of this node's DDS participant (from its own /parameter_events publisher)."""
        name, namespace = self.node.get_name(), self.node.get_namespace()
        for info in self.node.get_publishers_info_by_topic("/parameter_events"):
            if info.node_name == name and info.node_namespace == namespace:
                return bytes(info.endpoint_gid)[:GUID_PREFIX]
        return None

    def _heard(self, _msg) -> None:
        self.heard = time.monotonic()

    def _changed(self, event) -> None:
        self.alive = event.alive_count
        lost = self.lost
        if event.not_alive_count_change > 0:
            self.losses += 1
            lost = event.alive_count == 0
        elif event.alive_count > 0:
            lost = False
        if lost != self.lost:
            self.lost = lost
            self.lost_since = time.monotonic() if lost else self.lost_since
            if self.on_change is not None:
                self.on_change(lost)


class ClockWatch:
    """Under use_sim_time: whether /clock still comes, seen on the wall clock (the ROS clock stops with it).

    Two signs: the sim's /clock publisher lost its liveliness and /clock has been silent for LIVE_CLOCK_PAUSE and
    a lease (a killed or stopped sim: about 0.7 s), or the node's ROS time has not moved for `timeout` wall s (a
    sim that runs but ticks no more). Both are above the sim's lockstep_timeout (0.5 s): a lockstep sim waiting
    for a slow agent still ticks by then. A check that comes late (this node itself was busy, so /clock may sit
    unread in its queue) decides nothing and restarts the wait.
    `check()` on a wall timer every LIVELINESS_CHECK_PERIOD; `stopped` says why, or is "".
    """

    def __init__(self, node, timeout: float, on_change=None):
        self.node, self.timeout, self.on_change = node, timeout, on_change
        self.enabled = bool(node.get_parameter("use_sim_time").value)
        self.stopped = ""
        self.stops = 0  # times /clock was found stopped
        if not self.enabled:
            return
        self.liveliness = LivelinessWatch(node, ClockMsg, CLOCK_TOPIC, CLOCK_QOS, lambda lost: self.check())
        self._ros_ns = node.get_clock().now().nanoseconds
        self._moved = self._checked = time.monotonic()

    def check(self) -> str:
        if not self.enabled:
            return ""
        self.liveliness.poll()
        now, ros_ns = time.monotonic(), self.node.get_clock().now().nanoseconds
        late = now - self._checked > 3 * LIVELINESS_CHECK_PERIOD
        if late or ros_ns != self._ros_ns:
            self._moved = now
        self._checked, self._ros_ns = now, ros_ns
        stopped = self.stopped if late else ""
        if ros_ns > 0 and not late:  # before the first /clock, nothing has stopped (a node started before the sim)
            # A lost liveliness is a dead sim only once /clock is silent for longer than a live sim leaves it. With
            # a 0.2 s lease it is asserted every 0.13 s, and a loaded 2-core machine stalls the sim's DDS thread
            # that long: seen while /clock still came (the agent importing torch), and with the whole sim process
            # stalled 0.2 s while a lockstep sim waited for the agent (the fault suite at load 3-10).
            if self.liveliness.lost and now - self.liveliness.heard >= LIVE_CLOCK_PAUSE + LIVELINESS_LEASE:
                stopped = f"{CLOCK_TOPIC} stopped: its publisher (the sim) is gone, at {ros_ns * 1e-9:.2f} s"
            elif now - self._moved > self.timeout:
                stopped = (f"{CLOCK_TOPIC} stopped: no tick for {now - self._moved:.1f} wall s (clock_timeout "
                           f"{self.timeout:g} s), at {ros_ns * 1e-9:.2f} s")
        if bool(stopped) != bool(self.stopped):
            self.stops += bool(stopped)
            self.stopped = stopped
            if self.on_change is not None:
                self.on_change(stopped)
        self.stopped = stopped
        return stopped
