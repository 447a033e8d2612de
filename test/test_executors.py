"""qpicar_ros/ros/executors.py: the node's `executor` parameter picks what node_runner spins it on."""
import pytest
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from qpicar_ros.core.node_params import EXECUTORS
from qpicar_ros.ros import executors


def test_a_kind_outside_the_choices_is_refused():
    with pytest.raises(ValueError, match="executor must be one of"):
        executors.executor_kind("multi")


def test_events_falls_back_to_the_single_threaded_executor_where_rclpy_has_none(monkeypatch):
    monkeypatch.setattr(executors, "events_available", lambda: False)
    assert executors.executor_kind("events") == "single"
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        assert isinstance(executors.make_executor("events", context), SingleThreadedExecutor)
    finally:
        context.try_shutdown()


@pytest.mark.parametrize("kind", EXECUTORS)
def test_spin_ticks_timers_and_ends_at_the_context_shutdown(kind):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("spun", context=context, parameter_overrides=[Parameter("executor", value=kind)])
    node.declare_parameter("executor", "events")
    ticks = []

    def tick():
        ticks.append(1)
        if len(ticks) == 5:
            context.shutdown()  # what rclpy's SIGINT handler does

    node.create_timer(0.01, tick)
    try:
        executors.spin(node)
    except ExternalShutdownException:  # either executor's way to end at a shutdown inside a callback (node_runner
        pass  # takes it as the clean stop it is, as from rclpy.spin)
    assert len(ticks) == 5
    node.destroy_node()


def test_an_events_executor_is_made_while_sys_stderr_has_no_file_descriptor(capsys):
    context = rclpy.Context()  # capsys: sys.stderr is a stream without fileno(), as under the experiment's test
    rclpy.init(context=context)
    try:
        executor = executors.make_executor("events", context)
        executor.shutdown()
    finally:
        context.try_shutdown()
