"""The `main()` of every node, as in ros2/examples' minimal nodes, plus the process rules of msg_notes/faults.md.

- Ctrl-C or SIGTERM is a clean stop: `destroy_node` (where nodes save their files and stop the car)
  runs, then the process ends with `os._exit`, skipping an interpreter teardown that takes seconds
  with torch loaded (the DQN agent: ~4 s, beyond `ros2 launch`'s SIGTERM escalation).
- Only the first SIGINT stops the node; later ones are ignored, so the save they interrupted finishes.
  Ctrl-C reaches every node of a `ros2 launch` twice when launch has no terminal on stdin (scripts, CI):
  the terminal signals the process group, then launch signals each node. The second used to raise
  KeyboardInterrupt inside the agent's final save and lose every episode since the last autosave.
  SHUTDOWN_DEADLINE still bounds the stop.
- A node that cannot start (bad file, bad parameter, a second graph in the domain: the node class's
  `check_start()`, before the node is made) prints one line naming it and exits 1, no traceback.
- A signal during start-up ends the process quietly with 0: nothing ran, nothing was lost.
- Once shutdown has begun the process has SHUTDOWN_DEADLINE seconds; if DDS teardown hangs (seen after
  the launcher was killed), SIGALRM's default action ends it: it can never spin on as an orphan.
- A file still unsaved at the end (a crash log on a read-only mount, a failed final checkpoint save)
  is named in one line and the exit code is 1, so the launch that ran the node does not report success.
"""
import ctypes
import functools
import os
import signal
import sys
import time
import traceback

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from qpicar_ros.core import crashlog, unsaved
from qpicar_ros.ros import executors

SHUTDOWN_DEADLINE = 5  # s from the stop request to the end of the process, whatever hangs
SHUTDOWN_RACE_S = 0.5  # s an executor error may precede the context shutdown of the signal that caused it
# What a node raises when its files or parameters cannot be used: the message says which (start-up refusal).
REFUSALS = (ValueError, OSError, ParameterException)


def spin(node_class, args=None) -> None:
    """Init, spin `node_class()` until Ctrl-C or SIGTERM, destroy it, shut down, exit (never returns).

    The executor is the node's `executor` parameter (qpicar_ros/ros/executors.py; `single` for a node without one).

    rclpy's default signal handlers turn SIGINT and SIGTERM into a context
    shutdown, so `destroy_node` runs on both. Discovery range and domain come
    from the environment (the project's scripts and tests set both; see ros_env).
    """
    try:
        code = _run(node_class, args)
    except SystemExit as e:  # sys.exit() in a callback: its code is the node's
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except KeyboardInterrupt:  # Ctrl-C outside spin's handling (at the very start): nothing ran
        code = 0
    except BaseException:  # a bug: the traceback is the useful report
        traceback.print_exc()
        code = 1
    _ignore_late_interrupts()
    if code == 0:
        code = _unsaved_files(_name(node_class))
    exit_now(code)


def _ignore_late_interrupts() -> None:
    """From here on the exit code is decided: a Ctrl-C that Python delivers late (its KeyboardInterrupt comes at
    the next bytecode after rclpy's handler, possibly in the final flush: seen in CI as exit -2) changes nothing."""
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a trip still pending is skipped once ignored
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(node_class, args=None) -> int:
    """Everything `spin` does but the checks at the end and the exit; returns the exit code."""
    signal.signal(signal.SIGINT, _SIGINT)  # before rclpy.init: rclpy's handler calls the one it finds installed
    try:
        rclpy.init(args=args)
    except KeyboardInterrupt:
        return 0
    node = None
    try:
        try:
            check_start = getattr(node_class, "check_start", None)  # a node that refuses a second graph (the sim)
            if check_start is not None:
                check_start()
            node = node_class()
        except REFUSALS as err:
            if not rclpy.ok():  # Ctrl-C while starting: whatever failed, failed because of it
                return 0
            print(f"[ERROR] [{_name(node_class)}]: refusing to start: {one_line(err)}", file=sys.stderr)
            return 1
        except (KeyboardInterrupt, ExternalShutdownException, _rclpy.RCLError):
            if rclpy.ok():
                raise
            return 0
        _SIGINT.spinning = True
        executors.spin(node)  # on the executor the node's `executor` parameter names
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (_rclpy.RCLError, RuntimeError, AttributeError, TypeError):
        # A signal can shut the context down between the executor's context check and its wait set (an
        # RCLError), while it takes a message ("Unable to convert call argument '0' to Python object"), or as
        # rclpy.spin starts (the shutdown drops the global executor under it: "'NoneType' object has no
        # attribute 'add_node'", seen in CI after a SIGTERM right at start-up): all the same clean shutdown.
        # The take can fail a moment before the signal handler has shut the context down, so wait briefly for
        # that; a context that stays up means a real error.
        if not _context_ends(SHUTDOWN_RACE_S):
            raise
    finally:
        _SIGINT.stopping = True
        signal.alarm(SHUTDOWN_DEADLINE)
        if node is not None:
            node.destroy_node()
        try:
            rclpy.try_shutdown()
        except _rclpy.RCLError:
            # rclpy's signal handler shuts the context down on its own thread: it may finish between
            # try_shutdown's check and its shutdown ("rcl_shutdown already called"), the same clean end.
            if rclpy.ok():
                raise
    return 0


class _FirstSigint:
    """The SIGINT handler: KeyboardInterrupt once, as Python's own handler, until the node spins; nothing once the
    node is stopping. While it spins, rclpy's handler (which calls this one) has already shut the context down, and
    the executor ends by itself: a KeyboardInterrupt raised there would land inside a callback, which the
    EventsExecutor reports as a FATAL callback exception with its traceback."""

    stopping = False  # set by the first SIGINT, and when spinning ends for any other reason (SIGTERM)
    spinning = False

    def __call__(self, signum, frame):
        if self.stopping:
            return
        self.stopping = True
        if not self.spinning:
            raise KeyboardInterrupt


_SIGINT = _FirstSigint()


def _context_ends(within_s: float) -> bool:
    """True when rclpy's context is shut down now or within `within_s` seconds."""
    deadline = time.monotonic() + within_s
    while rclpy.ok():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def _unsaved_files(name: str) -> int:
    crashlog.flush_all()  # last retry of rows kept in memory
    missing = unsaved.pending()
    for path, reason in missing.items():
        print(f"[ERROR] [{name}]: {path}: {reason}", file=sys.stderr)
    return 1 if missing else 0


def exit_now(code: int) -> None:
    """Flush Python's and C's buffered output (rcutils logs through stdio), then end the process at once."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    os._exit(code)


def one_line(err: BaseException) -> str:
    """An exception as one line that names the file when the OS gave one."""
    if isinstance(err, OSError) and err.filename is not None and err.strerror:
        text = f"{err.filename}: {err.strerror}"
    else:
        text = str(err) or type(err).__name__
    return " ".join(text.split())


def _name(node_class) -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] not in ("", "-c") else node_class.__name__


def quiet_at_shutdown(callback):
    """A node's callback (a method) whose ROS calls race the context's shutdown ends quietly. Ctrl-C shuts the
    context down on rclpy's signal thread, possibly while a callback publishes ("publisher's context is invalid",
    which the EventsExecutor printed as a FATAL callback exception while the sim stopped) or counts publishers.
    With the context still up it is a real error and raises."""
    @functools.wraps(callback)
    def guarded(node, *args):
        try:
            return callback(node, *args)
        except _rclpy.RCLError:
            if node.context.ok():
                raise
    return guarded
