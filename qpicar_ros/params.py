"""Declaring node parameters with descriptors, ranges and choices, in one line each."""
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult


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
