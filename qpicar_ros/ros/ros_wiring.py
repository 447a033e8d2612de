"""The ROS wiring every node shares: parameter declaration, sonar subscriptions, latched QoS, /diagnostics.

    config = declare_params(node, RecoveryParams)    # every field of the dataclass, as a parameter

Nodes import this module, never each other: what two nodes both need lives here
(ROS) or in the ROS-free core.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray

from qpicar_ros.core import params
from qpicar_ros.core.layout import SONAR_BY_NAME, SONAR_SET_TOPIC
from qpicar_ros.ros.liveliness import (  # noqa: F401 - the nodes' wiring, importable from here with the rest
    CLOCK_QOS,
    CLOCK_TOPIC,
    LIVELINESS_CHECK_PERIOD,
    LIVELINESS_LEASE,
    ClockWatch,
    LivelinessWatch,
    with_lease,
)
from qpicar_ros.ros.messages import decode_sonar_set, stamp_ns

LOG_THROTTLE_SEC = 5.0  # s between repeats of a warning about the same kind of bad input
# Latched, so a late joiner (an agent started after a crash) knows recovery is on.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_TOPIC = "/diagnostics"
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


def warn_throttled(node, site: str, text: str) -> None:
    """node's warning `text`, at most once per LOG_THROTTLE_SEC (wall) per `site`, as rclpy's throttle_duration_sec
    (once per call site) logs it. rclpy looks up the caller's frame and source file (inspect, linecache, realpath)
    on every throttled call, also on the ones it then drops: in the training graph on the car profile the
    discretiser's readings paid that about once in six ticks (profiled: 123 calls in 6 s, 1.9 ms each under
    cProfile). Here a dropped one costs a clock read."""
    times = node.__dict__.setdefault("_qpicar_log_times", {})
    now = time.monotonic()
    if now - times.get(site, -LOG_THROTTLE_SEC) < LOG_THROTTLE_SEC:
        return
    times[site] = now
    node.get_logger().warning(text)


def declare(node, name, default, description, *, low=None, high=None, choices=None, read_only=False):
    """Declare `name` on `node` with a descriptor (and a range for numbers) and return its value.

    `choices` restricts a string parameter; it is written into the descriptor's
    constraint text and checked by `validate_choices`, which nodes register as
    their parameter callback.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        if isinstance(default, bool):
            raise TypeError(f"{name}: a bool parameter has no range")
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
    if choices is not None:
        descriptor.additional_constraints = "one of: " + ", ".join(choices)
        _choices_of(node)[name] = tuple(choices)
        if default not in choices:
            raise ValueError(f"{name}: default {default!r} is not one of {choices}")
    node.declare_parameter(name, default, descriptor)
    value = node.get_parameter(name).value
    if choices is not None and value not in choices:
        raise ValueError(f"parameter {name}={value!r} must be one of: {', '.join(choices)}")
    return value


def _choices_of(node) -> dict:
    if not hasattr(node, "_qpicar_choices"):
        node._qpicar_choices = {}
        node.add_on_set_parameters_callback(lambda params: validate_choices(node, params))
    return node._qpicar_choices


def validate_choices(node, params) -> SetParametersResult:
    """Refuse a runtime change of a choice parameter to a value outside its choices."""
    for p in params:
        allowed = node._qpicar_choices.get(p.name)
        if allowed is not None and p.value not in allowed:
            return SetParametersResult(successful=False, reason=f"{p.name} must be one of: {', '.join(allowed)}")
    return SetParametersResult(successful=True)


def declare_params(node, cls, writable=()):
    """Declare every parameter of dataclass `cls` (qpicar_ros/core/params.py) on `node`; return the dataclass.

    Parameters are read-only as their field says, except those named in `writable` (the node handles changes).
    """
    values = {spec.name: _declare_spec(node, spec, spec.read_only and spec.name not in writable)
              for spec in params.specs(cls)}
    return params.build(cls, values)


_ARRAY_TYPES = {float: Parameter.Type.DOUBLE_ARRAY, int: Parameter.Type.INTEGER_ARRAY, str: Parameter.Type.STRING_ARRAY}


def _declare_spec(node, spec: params.Spec, read_only: bool):
    if spec.accepts is not None:  # several types (a number or a [low, high] list): build() checks the value
        # An empty-list default is declared unset (None), as a params file's [] is.
        node.declare_parameter(spec.name, None if spec.default == [] else spec.default, ParameterDescriptor(
            description=spec.description, read_only=read_only, dynamic_typing=True))
        return node.get_parameter(spec.name).value
    if spec.default == []:
        # An empty default would make rclpy type the parameter BYTE_ARRAY and refuse a YAML list: declare the type.
        node.declare_parameter(spec.name, _ARRAY_TYPES[spec.array],
                               ParameterDescriptor(description=spec.description, read_only=read_only))
        return node.get_parameter_or(spec.name, Parameter(spec.name, value=[])).value
    return declare(node, spec.name, spec.default, spec.description, low=spec.low, high=spec.high,
                   choices=spec.choices, read_only=read_only)


def sonar_subscriptions(node, names, callback) -> list:
    """Subscribe the sonars `names` (reliable, keep last 10); `callback(name, msg)`."""
    return [
        node.create_subscription(Range, SONAR_BY_NAME[name].topic, lambda msg, n=name: callback(n, msg), 10)
        for name in names
    ]


class SonarSetSubscription:
    """`sonar/set` in (reliable, keep last 10, as the sonars): each well-formed message goes to
    `on_set(SonarSetStamps, readings)`; one of another layout is counted (`malformed`) and logged, never raised.

    `readings_of` (readings_from_set): the sonars whose readings each set must carry (the sim's layout,
    messages.SONAR_SET_READINGS_LABEL); `readings` are those captured in it, each (name, value, min_range, max_range,
    capture stamp) as its Range would bring it, for the node to feed as the headless loop feeds them (tick.
    ControlTick.sense): each reading, then the set. A set without them is counted `malformed` and not used.
    Without `readings_of`, `readings` is empty."""

    def __init__(self, node, on_set, readings_of=None):
        self.node, self.on_set, self.malformed = node, on_set, 0
        self.readings_of = None if readings_of is None else tuple(readings_of)
        self.subscription = node.create_subscription(Float64MultiArray, SONAR_SET_TOPIC, self._receive, 10)

    def _receive(self, msg: Float64MultiArray) -> None:
        try:
            stamps = decode_sonar_set(msg)
        except ValueError as err:
            self._not_used(str(err))
            return
        if self.readings_of is None:
            self.on_set(stamps, ())
        elif stamps.readings is None:
            self._not_used("no readings in it (readings_from_set:=true needs the sim's sets)")
        else:
            self.on_set(stamps, set_readings(stamps, self.readings_of))

    def _not_used(self, why: str) -> None:
        self.malformed += 1
        warn_throttled(self.node, "sonar_set_not_used", f"{SONAR_SET_TOPIC}: {why}; {self.malformed} so far, not used")


def set_readings(stamps, names) -> list[tuple]:
    """The readings of `names` a set carrying readings (SonarSetStamps) holds, each (name, value, min_range,
    max_range, capture stamp) as its Range would bring it; a sonar without a reading in the set is left out."""
    low, high = stamps.range_limits
    return [(name, stamps.readings[name], low, high, stamps.captures[name])
            for name in names if stamps.captures[name] is not None]


class SonarFeed:
    """A node's sonars `names` and `sonar/set` into its SonarInput (take_range, take_sonar_set), each message
    on the node's clock `now()`; after each, `on_input(now)`: the node takes a fresh set if one is complete.

    `from_set` (the readings_from_set parameter): no Range subscriptions; each `sonar/set` brings its readings
    (SonarSetSubscription's `readings_of`), through the same validation as a Range's (take_reading). One message a
    tick instead of seven, and the sim builds no Range nobody reads."""

    def __init__(self, node, sonar_input, names, now, on_input, from_set: bool = False):
        self.node, self.input, self.now, self.on_input = node, sonar_input, now, on_input
        self.ranges = [] if from_set else sonar_subscriptions(node, names, self._on_range)
        self.sets = SonarSetSubscription(node, self._on_set, names if from_set else None)
        self.last_set = None  # from_set: the newest set taken (SonarSetStamps, its readings too)

    def _on_range(self, name: str, msg: Range) -> None:
        now = self.now()
        take_range(self.node, self.input, name, msg, now)
        self.on_input(now)

    def _on_set(self, stamps, readings) -> None:
        now = self.now()
        for reading in readings:
            take_reading(self.node, self.input, *reading, now)
        take_sonar_set(self.node, self.input, stamps, now)
        self.last_set = stamps
        self.on_input(now)

    def status(self) -> DiagnosticStatus:
        return sonar_set_status(self.node, self.input, self.sets.malformed)


def take_sonar_set(node, sonar_input, stamps, now: float) -> bool:
    """Feed one `sonar/set` to a SonarInput; log one whose tick stamp is not trusted (throttled)."""
    bad = sonar_input.bad_sets
    used = sonar_input.sonar_set(stamps.tick_ns, stamps.captures, now)
    if sonar_input.bad_sets != bad:
        warn_throttled(node, "sonar_set_stamp", f"{SONAR_SET_TOPIC}: tick stamp {stamps.tick_ns * 1e-9:.3f} s is more "
                       f"than {sonar_input.stamp_tolerance_ns * 1e-9:g} s from the clock ({now:.3f} s): not used; "
                       f"{sonar_input.bad_sets} so far{clock_hint(node)}")
    return used


def clock_hint(node) -> str:
    """The fix for readings stamped far from the clock, when it is the usual one: a node started by hand on the
    wall clock beside the sim, which stamps simulated time (`ros2 run qpicar_ros discretiser` with its defaults).
    The launch files and `qpicar launch` set use_sim_time on every node of a sim graph themselves."""
    if node.get_parameter("use_sim_time").value:
        return ""
    if node.count_publishers(CLOCK_TOPIC):
        return f" (this node runs on the wall clock and {CLOCK_TOPIC} is published, by a simulator: start it with " \
               "--ros-args -p use_sim_time:=true)"
    return " (beside a simulator, start this node with --ros-args -p use_sim_time:=true)"


def sonar_set_status(node, sonar_input, malformed: int) -> DiagnosticStatus:
    """The /diagnostics entry of a node's `sonar/set` input: how its sets were grouped, and what was not used."""
    sets = sonar_input.sonars
    problems = [f"{n} {what}" for n, what in ((malformed, "of another layout"),
                                              (sonar_input.bad_sets, "stamped too far from the clock")) if n]
    if problems:
        level, message = WARN, f"sets not used: {', '.join(problems)}"
    elif sets.by_tick:
        level, message = OK, "readings grouped by capture stamps"
    else:
        level, message = OK, "no sonar/set seen: readings grouped by equal stamps (a driver without it)"
    return diagnostic_status(f"{node.get_name()}: {SONAR_SET_TOPIC}", level, message, {
        "seen": sets.by_tick, "late": sets.late_sets, "incomplete": sets.incomplete_sets,
        "bad_stamps": sonar_input.bad_sets, "malformed": malformed})


def metadata_problem(name: str, msg: Range) -> str | None:
    """Why `msg` is not a reading of sonar `name` (another frame, not ultrasound), or None."""
    frame = SONAR_BY_NAME[name].frame_id
    if msg.header.frame_id != frame or msg.radiation_type != Range.ULTRASOUND:
        return (f"frame {msg.header.frame_id!r}, radiation type {msg.radiation_type} "
                f"(expected {frame!r}, ULTRASOUND={Range.ULTRASOUND})")
    return None


def take_range(node, sonar_input, name: str, msg: Range, now: float) -> bool:
    """Feed one Range of sonar `name` to a SonarInput (core/sonar_input.py); log what is not used (throttled).

    The discretiser and the recovery read the sonars through this, so both refuse the same readings.
    """
    topic = SONAR_BY_NAME[name].topic
    problem = metadata_problem(name, msg)
    if problem is not None:
        sonar_input.refuse(name, problem, now)
        warn_throttled(node, "range_refused", f"{topic}: reading refused, not this sonar's: {problem}; "
                       f"{sonar_input.health[name].refused} so far")
        return False
    return take_reading(node, sonar_input, name, msg.range, msg.min_range, msg.max_range, stamp_ns(msg), now)


def take_reading(node, sonar_input, name: str, value: float, min_range: float, max_range: float, stamp: int,
                 now: float) -> bool:
    """Feed one reading of sonar `name` (a Range's, or one a `sonar/set` carries) to a SonarInput; log what is not
    used (throttled)."""
    topic = SONAR_BY_NAME[name].topic
    health = sonar_input.health[name]
    before = (health.bad_stamps, health.unstamped, health.invalid)
    used = sonar_input.reading(name, value, min_range, max_range, stamp, now)
    if health.bad_stamps != before[0]:
        warn_throttled(node, "range_stamp", f"{topic}: stamp {stamp * 1e-9:.3f} s is more than "
                       f"{sonar_input.stamp_tolerance_ns * 1e-9:g} s from the clock ({now:.3f} s): not used; "
                       f"{health.bad_stamps} so far{clock_hint(node)}")
    elif health.unstamped != before[1]:
        warn_throttled(node, "range_unstamped", f"{topic}: unstamped reading (stamp 0), dated by its receive time; "
                       f"{health.unstamped} so far")
    elif health.invalid != before[2]:
        warn_throttled(node, "range_invalid", f"{topic}: invalid reading {value} (valid: [{min_range}, "
                       f"{max_range}] or +-inf); {health.invalid} so far, not used")
    return used


_LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}


def sonar_statuses(node, sonar_input, now: float) -> list[DiagnosticStatus]:
    """One /diagnostics entry per monitored sonar of a SonarInput: what its readings did to the node's input."""
    stale = set(sonar_input.stale(now))
    statuses = []
    for name, health in sonar_input.health.items():
        level, message = sonar_input.condition(name, now, name in stale)
        statuses.append(diagnostic_status(
            f"{node.get_name()}: {SONAR_BY_NAME[name].topic}", _LEVELS[level], message, {
                "valid": health.valid, "invalid": health.invalid, "bad_stamps": health.bad_stamps,
                "unstamped": health.unstamped, "late": health.late, "refused": health.refused,
                "last_range": health.last_value, "age_s": round(sonar_input.age(name, now), 3),
                "no_echo_s": round(sonar_input.no_echo_for(name, now), 3)},
            hardware_id=SONAR_BY_NAME[name].frame_id))
    return statuses


def extra_publishers(counts: dict[str, int]) -> dict[str, int]:
    """The topics of {topic: publisher count} that have more than the one publisher they must have."""
    return {topic: n for topic, n in counts.items() if n > 1}


def publishers_status(node, topics) -> DiagnosticStatus:
    """ERROR when an input that must have one publisher has more (two graphs in one ROS domain, two sims).

    Logged once per change, so the cross-talk is named in the log as well as on /diagnostics.
    """
    counts = {topic: node.count_publishers(topic) for topic in topics}
    extra = extra_publishers(counts)
    text = ", ".join(f"{topic} has {n} publishers" for topic, n in extra.items())
    if extra and getattr(node, "_qpicar_extra_publishers", "") != text:
        node.get_logger().error(f"{text}: another graph in this ROS domain? (ROS_DOMAIN_ID, namespace)")
    node._qpicar_extra_publishers = text
    return diagnostic_status(f"{node.get_name()}: inputs", ERROR if extra else OK,
                             f"more than one publisher: {text}" if extra else "one publisher per input",
                             counts)


def diagnostic_status(name: str, level, message: str, values: dict, hardware_id: str = "") -> DiagnosticStatus:
    """One /diagnostics entry; every value is sent as its str()."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


class Diagnostics:
    """A node's /diagnostics publisher: `publish(statuses)` stamps them with the node's clock and sends them."""

    def __init__(self, node, qos=10):
        self.node = node
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, qos)

    def array(self, statuses) -> DiagnosticArray:
        array = DiagnosticArray(status=list(statuses))
        array.header.stamp = self.node.get_clock().now().to_msg()
        return array

    def publish(self, statuses) -> None:
        self.pub.publish(self.array(statuses))
