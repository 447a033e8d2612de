"""The `ros2 launch` description of a graph, for launch/*.launch.py (launch and launch_ros are imported only here).

The launch files take the same arguments as `qpicar launch` (graphs.parse_assignments), and refuse the
same ones:

    ros2 launch qpicar_ros sim_train.launch.py namespace:=/car1 seed:=1 agent.algorithm:=dqn

Every `param:=value` form is declared (with which nodes it sets and their config defaults), so
`--show-args` lists what can be passed; a declared argument left empty is not passed on, so each node
keeps its own config value. A command-line argument that is neither declared nor `node.param` of this
graph (a typo such as `sed:=1`) stops the launch with the message `qpicar launch` prints for it.
The launch files are meant to be launched themselves: an including launch file's own command-line
arguments would be refused too.

launch_ros carries only non-empty scalars and lists, so `carried` leaves out the parameters whose value is
`[]` or None (the sim's fidelity fields, an empty obstacle list): the node then keeps its declared default,
which is that same empty value (test_cli_launchfiles.py checks it for every node), just as the `[]` of a
params file, which `qpicar launch` writes, declares nothing.
"""
from qpicar_ros import graphs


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
    return [f"{k}:={v}" for k, v in configurations.items()
            if _is_assignment(k, specs) and not (k in declared and v == "")]


def launch_description(graph_name: str):
    """The LaunchDescription of `graph_name`: declared arguments and one Node per NodeSpec; a node's exit ends it."""
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch_ros.actions import Node

    from launch import LaunchDescription

    # Declared: the graph's arguments and the recorder's, which record:=true adds (graphs.graph_for).
    declared = graphs.graph(graph_name) + (graphs.RECORDER,)

    def nodes(context, *args, **kwargs):
        configured = context.launch_configurations
        specs = graphs.graph_for(graph_name, [f"{k}:={v}" for k, v in configured.items() if k == "record"])
        items = assignments(configured, getattr(context, "argv", None), specs)
        overrides, launch_args = graphs.parse_assignments(items, specs)
        return [
            Node(
                package=graphs.PACKAGE, executable=spec.executable, name=spec.name,
                namespace=launch_args.get("namespace", ""),
                parameters=[carried(graphs.node_parameters(spec, overrides.get(spec.name)))],
                output="screen", emulate_tty=True, on_exit=node_exit(spec.name),
            )
            for spec in specs
        ]

    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value="", description=text)
          for name, text in launch_arguments(declared).items()),
        OpaqueFunction(function=nodes),
    ])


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


def _is_assignment(key: str, specs) -> bool:
    """Launch configurations meant for this graph (an including launch file may hold others)."""
    if key in graphs.LAUNCH_ARGUMENTS:
        return True
    node, dot, _ = key.partition(".")
    return (dot and node in {s.name for s in specs}) or any(key in graphs._declared(s) for s in specs)
