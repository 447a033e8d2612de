"""What the tick's parts report to (qpicar_ros/core/tick.py), as Protocols: the nodes publish, the ControlTick
feeds the other parts. A sink whose methods do not match is found by mypy (scripts/test.sh), not at run time."""
from typing import Protocol

from qpicar_ros.core.message_records import CrashEvent, RecoveryEnd


class AgentOutput(Protocol):
    """AgentSide's `out`: the agent node, or the ControlTick of one process."""

    def command(self, linear_x: float, angular_z: float, answers_ns: int, received: float) -> None:
        """The one command answering the state stamped `answers_ns` (received: when that state arrived, s)."""

    def episode_ended(self) -> None:
        """A crash state ended the agent's episode."""

    def warn(self, text: str, throttle: bool) -> None: ...

    def bad(self, text: str) -> None:
        """No command for this state (the input is not ready): the car stops."""


class RecoveryOutput(Protocol):
    """RecoverySide.deliver's `out`, called in the protocol's order: crash, end, active, command."""

    def crash(self, event: CrashEvent) -> None: ...

    def end(self, end: RecoveryEnd) -> None: ...

    def active(self, active: bool) -> None: ...

    def command(self, linear_x: float, angular_z: float, answers_ns: int) -> None: ...
