"""Which rclpy executor a node spins on: its `executor` parameter (node_params.ExecutorParams).

    executor = make_executor("events")        # rclpy.experimental.EventsExecutor, else SingleThreadedExecutor
    spin(node)                                # node_runner: the node's own choice, until the context shuts down

`events` (the default of the training graph's nodes) is rclpy's experimental EventsExecutor: a C++ event queue
that does not rebuild a wait set for every message, ~3x the ticks/s of the SingleThreadedExecutor in the
lockstep closed loop (README, "Benchmarks"). Where rclpy has none (older than Jazzy's 7.1), `events` falls back
to the SingleThreadedExecutor, and `executor_kind` says so. `single` is the SingleThreadedExecutor (the path
every node took before the parameter; `rclpy.spin`'s executor).
"""
import sys

from qpicar_ros.core.node_params import EXECUTORS

SPIN_TIMEOUT_S = 0.1  # wall s one spin_once waits: how often the loop looks at the context


def events_available() -> bool:
    try:
        from rclpy.experimental import EventsExecutor  # noqa: F401
    except ImportError:
        return False
    return True


def executor_kind(requested: str) -> str:
    """The executor `requested` runs on here: `events` only where rclpy has it."""
    if requested not in EXECUTORS:
        raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {requested!r}")
    return "events" if requested == "events" and events_available() else "single"


def make_executor(requested: str, context=None):
    """A new executor of kind `requested` (executor_kind) on `context` (default: rclpy's global one)."""
    if executor_kind(requested) == "events":
        return _events_executor(context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def _events_executor(context):
    """EventsExecutor() enables faulthandler on sys.stderr, which needs a file descriptor: a sys.stderr replaced by a
    stream without one (pytest's capsys, an IDE's console) made it raise; the process's own stderr is used then."""
    from rclpy.experimental import EventsExecutor

    stderr = sys.stderr
    try:
        stderr.fileno()
    except (AttributeError, OSError, ValueError):  # io.UnsupportedOperation is both an OSError and a ValueError
        sys.stderr = sys.__stderr__
    try:
        return EventsExecutor(context=context)
    finally:
        sys.stderr = stderr


def spin(node) -> None:
    """Spin `node` on the executor its `executor` parameter names (`single` when it declares none) until its
    context shuts down (Ctrl-C, SIGTERM: rclpy's signal handlers). Callback exceptions propagate, as from
    rclpy.spin."""
    requested = node.get_parameter("executor").value if node.has_parameter("executor") else "single"
    kind = executor_kind(requested)
    if kind != requested:
        node.get_logger().warning(f"executor {requested}: this rclpy has no EventsExecutor, spinning on {kind}")
    executor = make_executor(kind, node.context)
    executor.add_node(node)
    try:
        if kind == "single":
            executor.spin()  # as rclpy.spin: ExternalShutdownException at the context's shutdown
            return
        # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1.6 neither ticked timers nor stopped at the
        # context's shutdown here; spin_once does both (the context's shutdown wakes it).
        while node.context.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    finally:
        _shut_down(executor)


# Wall s shutdown waits for a spin to end: none runs here (spin_once has returned), so this only bounds a hang.
EXECUTOR_SHUTDOWN_S = 2.0


def _shut_down(executor) -> None:
    """Shut `executor` down, removing the callbacks it registered with rcl. rclpy's EventsExecutor aborts the
    process from its destructor when any are left ("Destroying callback manager with callbacks remaining", then
    SIGABRT: exit -6 after a clean Ctrl-C, seen once in CI when a signal hit the sim's shutdown). So a shutdown
    that fails (an exception, or False: the spin lock not taken) is logged to stderr and the executor is kept
    alive to the process's end: a leak at exit, instead of an abort after everything was saved."""
    try:
        failure = None if executor.shutdown(timeout_sec=EXECUTOR_SHUTDOWN_S) else f"not done in {EXECUTOR_SHUTDOWN_S} s"
    except Exception as err:  # noqa: BLE001 - any failure here must not become an abort
        failure = f"{type(err).__name__}: {err}"
    if failure is None:
        return
    print(f"executor shutdown failed ({failure})", file=sys.stderr)
    if type(executor).__name__ == "EventsExecutor":
        import ctypes

        ctypes.pythonapi.Py_IncRef(ctypes.py_object(executor))  # not even interpreter finalisation destroys it
