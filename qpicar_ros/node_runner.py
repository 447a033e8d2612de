"""The `main()` of every node, as in ros2/examples' minimal nodes."""
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy


def spin(node_class, args=None) -> None:
    """Init, spin `node_class()` until Ctrl-C or SIGTERM, destroy it, shut down.

    rclpy's default signal handlers turn SIGINT and SIGTERM into a context
    shutdown, so `destroy_node` (where nodes save their files and stop the
    car) runs on both. Discovery range and domain come from the environment
    (the project's scripts and tests set both; see ros_env).
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        # A signal can shut the context down between the executor's context check and its
        # wait-set creation; that is the same clean shutdown, reported as an RCLError.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
