"""What launch/*.launch.py share (launch and launch_ros are imported only by them and here, and only when used).

Each launch file shows its Nodes and its main arguments; graph_launch_description adds the rest:

    Node(package="qpicar_ros", executable="agent", name="agent", parameters=[graph_parameters("sim", "agent")])

graph_parameters is a params file made when the node starts, from the graph's one definition in core/graphs.py
(config YAML, the graph's parameters, the command line's), as `qpicar launch` makes it. The launch files take
the same arguments as `qpicar launch` (graphs.parse_assignments), and refuse the same ones:

    ros2 launch qpicar_ros sim_train.launch.py namespace:=/car1 seed:=1 agent.algorithm:=dqn

Every `param:=value` form is declared (with which nodes it sets and their config defaults), so
`--show-args` lists what can be passed; a declared argument left empty is not passed on, so each node
keeps its own config value. A command-line argument that is neither declared nor `node.param` of this
graph (a typo such as `sed:=1`) stops the launch with the message `qpicar launch` prints for it.
The launch files are meant to be launched themselves: an including launch file's own command-line
arguments would be refused too.

`carried` leaves out the parameters whose value is `[]` or None (the sim's fidelity fields, an empty obstacle
list; launch_ros refused them when it carried a dict, issue 22): the node then keeps its declared default,
which is that same empty value (test_cli_launchfiles.py checks it for every node), just as the `[]` of a
params file, which `qpicar launch` writes, declares nothing.
"""
import functools
import tempfile

import yaml

from qpicar_ros.core import graphs


def launch_arguments(specs) -> dict[str, str]:
    """{argument name: description}: the launch arguments, then every parameter some node of `specs` declares."""
    arguments = dict(graphs.LAUNCH_ARGUMENTS)
    setters: dict[str, list[str]] = {}
    for spec in specs:
        for name, value in graphs._declared(spec).items():
            setters.setdefault(name, []).append(f"{spec.name}: {value!r}")
    for name in sorted(setters):
        arguments.setdefault(name, f"set {name} on every node that declares it (now {'; '.join(setters[name])}); "
                                   f"NODE.{name}:=value sets it on one node only")
    return arguments


def assignments(configurations: dict, argv, specs) -> list[str]:
    """The `name:=value` items of this launch, for graphs.parse_assignments.

    configurations: the launch configurations (declared arguments, empty when not given, and whatever the
    command line or an including file set); argv: the command line, whose every item must be ours.
    """
    declared = launch_arguments(specs)
    command_line = [item for item in argv or () if ":=" in item]
    graphs.parse_assignments(command_line, specs)  # ValueError for an unknown name, as `qpicar launch`
    names = {s.name for s in specs}
    return [f"{k}:={v}" for k, v in configurations.items()
            if _is_assignment(k, declared, names) and not (k in declared and v == "")]


def graph_launch_description(graph_name: str, arguments, nodes):
    """A launch file's LaunchDescription: its own `arguments`, then every other one `qpicar launch` takes for
    the graph (launch_arguments), the refusal of unknown ones, and its `nodes` under the `namespace` argument,
    each of which ends the launch when it exits (node_exit). `nodes` must be the graph's, in graphs.py's order
    (the recorder last): the launch file shows them, graphs.py stays their one definition."""
    from launch.actions import DeclareLaunchArgument, GroupAction, OpaqueFunction, RegisterEventHandler
    from launch.event_handlers import OnProcessExit
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import PushROSNamespace

    from launch import LaunchDescription

    specs = graphs.graph(graph_name) + (graphs.RECORDER,)
    shown = [(node.node_package, node.node_executable) for node in nodes]
    if shown != [(graphs.PACKAGE, s.executable) for s in specs]:
        raise ValueError(f"the launch file's nodes {shown} are not graph {graph_name!r} of qpicar_ros/core/graphs.py")
    declared = launch_arguments(specs)
    own = {argument.name for argument in arguments}
    if own - set(declared):
        raise ValueError(f"{sorted(own - set(declared))}: no argument of graph {graph_name!r}")

    def refuse_unknown(context):
        assignments(context.launch_configurations, getattr(context, "argv", None),
                    _specs(graph_name, context.launch_configurations))
        return []

    return LaunchDescription([
        *arguments,
        *(DeclareLaunchArgument(name, default_value="", description=text)
          for name, text in declared.items() if name not in own),
        OpaqueFunction(function=refuse_unknown),
        *(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=node_exit(spec.name)))
          for node, spec in zip(nodes, specs, strict=True)),
        GroupAction([PushROSNamespace(LaunchConfiguration("namespace")), *nodes]),
    ])


def launched_parameters(graph_name: str, node_name: str, configurations: dict) -> dict:
    """What node `node_name` of the graph starts with, given the launch configurations (carried: see above)."""
    specs = _specs(graph_name, configurations)
    overrides, _ = graphs.parse_assignments(assignments(configurations, None, specs), specs)
    spec = next(s for s in specs if s.name == node_name)
    return carried(graphs.node_parameters(spec, overrides.get(spec.name)))


def graph_parameters(graph_name: str, node_name: str):
    """The `parameters=[...]` entry of a launch file's Node: a params file, written when the node starts, of
    launched_parameters (the config YAML, graphs.py's parameters, the command line's), applying under any namespace."""
    return _parameters_file_class()(graph_name, node_name)


@functools.cache
def _parameters_file_class():
    # Made on first use, so that this module imports without launch (test_ros2_tools, the pip route).
    from launch import Substitution

    class GraphParametersFile(Substitution):
        def __init__(self, graph_name: str, node_name: str):
            super().__init__()
            self.graph_name, self.node_name = graph_name, node_name

        def describe(self) -> str:
            return f"parameters of {self.node_name} in graph {self.graph_name} (qpicar_ros/core/graphs.py)"

        def perform(self, context) -> str:
            parameters = launched_parameters(self.graph_name, self.node_name, context.launch_configurations)
            # As launch_ros writes a dict of parameters: a file of its own, left for the node to read.
            with tempfile.NamedTemporaryFile("w", prefix=f"qpicar_{self.node_name}_", suffix=".yaml",
                                             delete=False) as f:
                yaml.safe_dump({"/**": {"ros__parameters": parameters}}, f, sort_keys=False)
            return f.name

    return GraphParametersFile


def if_recording(graph_name: str):
    """The recorder Node's condition: the command line's record:=true, read as `qpicar launch` reads it."""
    from launch import Condition

    return Condition(predicate=lambda context: graphs.RECORDER in _specs(graph_name, context.launch_configurations))


def _specs(graph_name: str, configurations: dict) -> tuple[graphs.NodeSpec, ...]:
    """The graph's nodes for these launch configurations: the recorder too if record is true."""
    record = configurations.get("record", "")
    return graphs.graph_for(graph_name, [f"record:={record}"] if record else [])


def node_exit(name: str):
    """The `on_exit` of node `name`: the launch ends with it, and fails unless it stopped cleanly (exit 0).

    Every node of a graph is needed: no car without its driver, no tick without the sim, no command without the
    agent. `Shutdown` alone ends `ros2 launch` with 0 even when the hardware driver died; an exception raised by
    an event handler is what launch turns into its exit code 1 ("Caught exception in launch: ..."), the rule of
    `qpicar launch` (msg_notes/faults.md).
    """
    from launch.actions import Shutdown

    def exited(event, context):
        if event.returncode != 0:
            raise NodeFailed(f"node {name} exited with code {event.returncode}: not a clean stop")
        return [Shutdown(reason=f"node {name} exited")]

    return exited


class NodeFailed(RuntimeError):
    """A node of the graph ended with a non-zero code (ros2 launch then exits 1)."""


def carried(parameters: dict) -> dict:
    """`parameters` without the values launch_ros cannot pass ([] and None: "keep the declared default")."""
    return {name: value for name, value in parameters.items() if value is not None and value != []}


def _is_assignment(key: str, declared, names) -> bool:
    """Launch configurations meant for this graph (an including launch file may hold others): a declared
    argument (launch_arguments: those of every graph and every parameter a node declares), or `node.param`."""
    node, dot, _ = key.partition(".")
    return key in declared or bool(dot and node in names)
