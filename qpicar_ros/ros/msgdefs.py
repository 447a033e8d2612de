"""Complete ROS 2 message definitions (`ros2msg` text) from the installed .msg files (no ROS needed).

    full_definition("nav_msgs/msg/Odometry")   # Odometry.msg, then every type it uses, each behind a delimiter

The text is what rosbag2 stores in an MCAP schema (rosbag2's docs/message_definition_encoding.md):
the top-level .msg file verbatim, then each type it depends on, recursively and once each, as a line of
80 '=', a line `MSG: pkg/msg/Name`, and that .msg file verbatim. Readers without the message packages
(Foxglove, rosbags, mcap-ros2-support) decode the recording from it.

The .msg files are where ament installs them, `<prefix>/share/<pkg>/msg/<Name>.msg`, for a prefix on
AMENT_PREFIX_PATH (a sourced ROS install) or this Python's prefix (the pip route's wheels put them there).
"""
import os
import re
import sys
from functools import cache
from pathlib import Path

DELIMITER = "=" * 80
PRIMITIVES = frozenset((
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
))
_FIELD_TYPE = re.compile(r"^\s*([A-Za-z][\w/]*)")  # the type of a field or constant line, before any [ or <=


class DefinitionNotFound(LookupError):
    """No .msg file of the type is installed in any prefix searched."""


def split_type(type_name: str) -> tuple[str, str]:
    """'sensor_msgs/msg/Range' or 'sensor_msgs/Range' -> ('sensor_msgs', 'Range')."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {type_name!r}")


def search_prefixes() -> list[Path]:
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return prefixes + [Path(sys.prefix)]


def msg_file(package: str, name: str, prefixes=None) -> Path:
    for prefix in prefixes if prefixes is not None else search_prefixes():
        path = Path(prefix) / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    raise DefinitionNotFound(f"{package}/msg/{name}: no {name}.msg under share/{package}/msg in any prefix "
                             f"(AMENT_PREFIX_PATH, {sys.prefix})")


def field_types(text: str, package: str) -> list[tuple[str, str]]:
    """The non-primitive (package, name) types a .msg text uses, in order of first use."""
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        match = _FIELD_TYPE.match(line)
        if not match or match.group(1) in PRIMITIVES:  # constants are always of a primitive type
            continue
        base = match.group(1)
        dep = split_type(base) if "/" in base else (package, base)
        if dep not in found:
            found.append(dep)
    return found


@cache
def full_definition(type_name: str) -> str:
    """The complete `ros2msg` definition of `type_name` ('pkg/msg/Name'); DefinitionNotFound if a file is missing."""
    return _full_definition(type_name, tuple(search_prefixes()))


def _full_definition(type_name: str, prefixes) -> str:
    top = split_type(type_name)
    texts = {}
    order = []
    pending = [top]
    while pending:  # depth first, each type once
        package, name = pending.pop(0)
        if (package, name) in texts:
            continue
        text = msg_file(package, name, prefixes).read_text()
        texts[(package, name)] = text
        order.append((package, name))
        pending = [d for d in field_types(text, package) if d not in texts] + pending
    parts = [texts[top].rstrip("\n")]
    for package, name in order[1:]:
        parts.append(f"{DELIMITER}\nMSG: {package}/msg/{name}\n{texts[(package, name)].rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
