"""The sinks the tick's parts report to are typed (qpicar_ros/core/outputs.py), so mypy (mypy.ini, run by
scripts/test.sh over qpicar_ros/) finds a sink whose methods do not match before anything runs."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SINKS = '''
from qpicar_ros.core.tick import AgentSide, RecoverySide, RecoveryTick


class AgentSink:
    def command(self, linear_x: float, angular_z: float{agent_extra}) -> None: ...
    def episode_ended(self) -> None: ...
    def warn(self, text: str, throttle: bool) -> None: ...
    def bad(self, text: str) -> None: ...


class RecoverySink:
    def crash(self, event) -> None: ...
    def end(self, end) -> None: ...
    def active(self, active: bool) -> None: ...
    def command(self, linear_x: float, angular_z: float{recovery_extra}) -> None: ...


def wire(core, car, tick: RecoveryTick) -> None:
    AgentSide(core, car, AgentSink(), lambda: 0.0)
    RecoverySide.deliver(tick, RecoverySink())
'''


def mypy(tmp_path, source: str) -> subprocess.CompletedProcess:
    pytest.importorskip("mypy")
    path = tmp_path / "sinks.py"
    path.write_text(source)
    # From the checkout, with its config and cache (.mypy_cache, shared with scripts/test.sh's run).
    return subprocess.run([sys.executable, "-m", "mypy", "--config-file", str(ROOT / "mypy.ini"), str(path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_sinks_with_the_protocols_methods_pass(tmp_path):
    result = mypy(tmp_path, SINKS.format(agent_extra=", answers_ns: int, received: float",
                                         recovery_extra=", answers_ns: int"))
    assert result.returncode == 0, result.stdout + result.stderr


def test_a_sink_called_with_more_arguments_than_it_takes_is_an_error(tmp_path):
    result = mypy(tmp_path, SINKS.format(agent_extra="", recovery_extra=""))
    assert result.returncode == 1, result.stdout + result.stderr
    assert 'Argument 3 to "AgentSide" has incompatible type "AgentSink"; expected "AgentOutput"' in result.stdout
    assert 'incompatible type "RecoverySink"; expected "RecoveryOutput"' in result.stdout
