"""The `ros-single` path: the graph's nodes built in the experiment's process, on its executor."""


class InProcessGraph:
    """Nodes of a graph built in this process on `executor` (the launcher's handle, for one process)."""

    def __init__(self, specs, node_overrides: dict, executor, context):
        import rclpy.logging
        from rclpy.parameter import Parameter

        from qpicar_ros.core import graphs

        self.processes = []  # no child processes: memory is this process's
        self.executor = executor
        self.nodes = []
        for spec in specs:
            params = graphs.node_parameters(spec, node_overrides.get(spec.name))
            overrides = [Parameter(k, value=list(v) if isinstance(v, tuple) else v) for k, v in params.items()]
            # The processes path writes node output to graph.log; here it would flood the progress lines.
            rclpy.logging.set_logger_level(spec.name, rclpy.logging.LoggingSeverity.WARN)
            node = node_class(spec.executable)(context=context, parameter_overrides=overrides)
            executor.add_node(node)
            self.nodes.append(node)

    def alive(self) -> bool:
        return True

    def stop(self, timeout: float = 10.0) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()  # the agent saves its checkpoint here, as on Ctrl-C
        self.nodes = []


def node_class(executable: str):
    """The node class behind a console script (`module:main` -> the module's one Node subclass)."""
    import importlib
    from importlib import metadata

    from rclpy.node import Node

    from qpicar_ros.cli.entry_points import node_module

    (entry,) = [ep for ep in metadata.entry_points(group="console_scripts", name=executable)
                if ep.value.startswith(("qpicar_ros.", "sim_bridge."))]
    module = importlib.import_module(node_module(entry.value))
    (cls,) = [c for c in vars(module).values()
              if isinstance(c, type) and issubclass(c, Node) and c is not Node and c.__module__ == module.__name__]
    return cls
