"""A SimNode that read config/sim.yaml and then the given parameter files, as `ros2 run qpicar_ros sim --ros-args
--params-file config/sim.yaml --params-file FILE` does (not collected by pytest)."""
from contextlib import contextmanager

import rclpy
from rclpy.context import Context

from qpicar_ros.core import graphs
from sim_bridge.sim_node import SimNode


@contextmanager
def sim_node_from(*params_files):
    """The node on a private context of its own; destroyed and the context shut down on leaving."""
    context = Context()
    args = ["--ros-args", "--params-file", str(graphs.config_dir() / "sim.yaml")]
    for path in params_files:
        args += ["--params-file", str(path)]
    rclpy.init(context=context, args=args)
    try:
        node = SimNode(context=context)
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()
