"""Shared fixtures: every test process runs DDS on localhost in a domain of its own."""
import os
import time

import pytest

from qpicar_ros.ros_env import claim_domain_id, localhost_only

# Before any rclpy context exists: rclpy reads both at init.
localhost_only()
os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())


@pytest.fixture
def ros_context():
    """A fresh rclpy context, shut down after the test."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


@pytest.fixture
def spin_until(executor):
    """spin_until(predicate, timeout=5.0) -> bool: spin the executor until predicate() holds."""

    def _spin_until(predicate, timeout=5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.01)
        return predicate()

    return _spin_until


@pytest.fixture(scope="session")
def colcon_install(tmp_path_factory):
    """The package built by colcon in a workspace outside the checkout (test/colcon_ws.py); its install prefix."""
    from colcon_ws import build

    return build(tmp_path_factory.mktemp("colcon"))
