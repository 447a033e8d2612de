"""The ROS wiring every node shares: parameter declaration, sonar subscriptions, latched QoS, /diagnostics.

    config = declare_params(node, RecoveryParams)    # every field of the dataclass, as a parameter

Nodes import this module, never each other: what two nodes both need lives here
(ROS) or in the ROS-free core.
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Range

from qpicar_ros import params
from qpicar_ros.layout import SONAR_BY_NAME

LOG_THROTTLE_SEC = 5.0  # s between repeats of a warning about the same kind of bad input
# Latched, so a late joiner (an agent started after a crash) knows recovery is on.
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DIAGNOSTICS_TOPIC = "/diagnostics"
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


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
    """Declare every parameter of dataclass `cls` (qpicar_ros/params.py) on `node`; return the dataclass.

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
