"""One parameter schema: dataclass fields that are node parameters (no ROS; msg_notes/README.md).

    @dataclass(frozen=True)
    class RecoveryConfig:
        thresholds: Thresholds = params.group(Thresholds)      # its fields, flattened into this one
        reverse_steps: int = params.field(3, "random reverse steps after a crash", low=0, high=20)

    params.specs(RecoveryConfig)             # every parameter: name, default, description, range, choices
    params.build(RecoveryConfig, values)     # the dataclass from {parameter name: value} (node or YAML)
    params.values(config)                    # and back: {parameter name: value}

A node declares its dataclasses with qpicar_ros.ros.ros_wiring.declare_params; the
headless runner and the Gymnasium env build the same dataclasses from plain
dicts, so a parameter has one name, one default, one description and one range
everywhere. A parameter is named after its field unless `name=` says otherwise.
"""
import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

_PARAM = "qpicar_param"
_GROUP = "qpicar_group"
_IN_CODE = "qpicar_in_code"


@dataclass(frozen=True)
class Spec:
    """One node parameter of a dataclass field."""

    name: str  # the node parameter
    path: tuple[str, ...]  # field names from the outer dataclass down to this field
    default: object  # as a parameter value: lists for tuples, flattened for tuples of tuples
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True
    array: type | None = None  # element type of a list parameter (declared with it even when empty)
    to_field: Callable | None = None  # parameter value -> field value (None: as is)
    field_type: type | None = None  # type of the field's default (tuple or list for a list parameter)
    # A parameter of more than one type (declared with dynamic typing): value -> why it cannot be one, or None.
    accepts: Callable | None = None

    def check(self, value) -> str | None:
        """Why `value` cannot be this parameter (type, range, choices), or None."""
        if self.accepts is not None:
            why = self.accepts(value)
            return None if why is None else f"{self.name}={value!r}: {why}"
        kind = type(self.default)
        if kind is list:
            if not isinstance(value, list | tuple):
                return f"{self.name}={value!r}: expected a list"
            # The element that is wrong, by index: "expected list" for [0.5, nan, 0.1] did not say which, or why.
            bad = next((i for i, v in enumerate(value) if not _is_a(v, self.array)), None)
            if bad is not None:
                return f"{self.name}[{bad}] = {value[bad]!r}: {_expected(value[bad], self.array)}"
        elif not _is_a(value, kind):
            return f"{self.name}={value!r}: {_expected(value, kind)}"
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            return f"{self.name}={value!r}: outside [{self.low}, {self.high}]"
        if self.choices is not None and value not in self.choices:
            return f"{self.name}={value!r}: not one of {', '.join(self.choices)}"
        return None


def _expected(value, kind) -> str:
    if kind is float and isinstance(value, float) and math.isnan(value):
        return "not a number (NaN)"
    return f"expected {kind.__name__}"


def _is_a(value, kind) -> bool:
    if kind is float:  # an integer literal is a fine float (YAML `1` for 1.0)
        return isinstance(value, int | float) and not isinstance(value, bool) and not math.isnan(value)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)


def field(default, description: str, *, low=None, high=None, choices=None, read_only: bool = True,
          name: str | None = None, array: type | None = None, to_field: Callable | None = None,
          accepts: Callable | None = None):
    """A dataclass field that is a node parameter; read-only unless the node handles changes.

    With `accepts` (value -> why not, or None) the parameter may take values of several types (a number or a
    list, say): that check replaces the type and range checks, and nodes declare it with dynamic typing."""
    meta = {_PARAM: {"description": description, "low": low, "high": high,
                     "choices": tuple(choices) if choices is not None else None, "read_only": read_only,
                     "name": name, "array": array, "to_field": to_field, "accepts": accepts}}
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: list(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def group(cls):
    """A dataclass field holding another parameter dataclass, whose parameters join this one's."""
    return dataclasses.field(default_factory=cls, metadata={_GROUP: cls})


def in_code(factory):
    """A dataclass field that is not a node parameter: set in code, left at its default by `build`."""
    return dataclasses.field(default_factory=factory, metadata={_IN_CODE: True})


def specs(cls) -> tuple[Spec, ...]:
    """Every parameter of dataclass `cls`, groups flattened, in field order; duplicate names are refused."""
    out = tuple(_specs(cls, ()))
    names = [s.name for s in out]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise TypeError(f"{cls.__name__}: parameter names used twice: {', '.join(duplicates)}")
    return out


def _specs(cls, path):
    defaults = cls()
    for f in dataclasses.fields(cls):
        if _GROUP in f.metadata:
            yield from _specs(f.metadata[_GROUP], (*path, f.name))
            continue
        if _IN_CODE in f.metadata:
            continue
        if _PARAM not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name} is neither params.field nor params.group")
        m = dict(f.metadata[_PARAM])
        name = m.pop("name") or f.name
        field_default = getattr(defaults, f.name)
        default = _as_parameter(field_default)
        array = m.pop("array") or (type(default[0]) if isinstance(default, list) and default else None)
        yield Spec(name, (*path, f.name), default, array=array, field_type=type(field_default), **m)


def _as_parameter(value):
    """A field value as a parameter value: tuples become lists, tuples of tuples flat lists."""
    if isinstance(value, tuple | list):
        flat = []
        for v in value:
            flat.extend(v) if isinstance(v, tuple | list) else flat.append(v)
        return flat
    return value


def build(cls, values: Mapping):
    """Dataclass `cls` from {parameter name: value}; names of other dataclasses are ignored.

    Raises ValueError on a value of the wrong type, outside its range or its choices (what a node refuses too).
    """
    problems = [p for s in specs(cls) if s.name in values and (p := s.check(_plain(values[s.name]))) is not None]
    if problems:
        raise ValueError("bad parameters: " + "; ".join(problems))
    return _build(cls, values)


def _build(cls, values: Mapping):
    kwargs = {}
    for s in _specs(cls, ()):
        if len(s.path) == 1 and s.name in values:
            kwargs[s.path[0]] = _field_value(s, _plain(values[s.name]))
    for f in dataclasses.fields(cls):
        if _GROUP in f.metadata:
            kwargs[f.name] = _build(f.metadata[_GROUP], values)
    return cls(**kwargs)


def _plain(value):
    """Array parameters come back from rclpy as array.array: plain lists here."""
    return value if value is None or isinstance(value, str | bool | int | float | list | tuple) else list(value)


def _field_value(spec: Spec, value):
    if spec.to_field is not None:
        return spec.to_field(value)
    if isinstance(spec.default, list):
        return spec.field_type(value)
    if isinstance(spec.default, float):
        return float(value)
    return value


def values(instance) -> dict:
    """{parameter name: value} of a parameter dataclass instance (what build() turns back into it)."""
    out = {}
    for s in specs(type(instance)):
        value = instance
        for name in s.path:
            value = getattr(value, name)
        out[s.name] = _as_parameter(value)
    return out


def defaults(cls) -> dict:
    return {s.name: s.default for s in specs(cls)}
