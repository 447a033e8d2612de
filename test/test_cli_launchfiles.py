"""launch/*.launch.py under the real launch and launch_ros, walked without starting a process (test_ros2_tools.py
runs the files under `ros2 launch`).

What is checked is what could go wrong in our files: they compile, show the nodes of the right graph of
qpicar_ros/core/graphs.py with existing executables and config files, honour the namespace and name:=value
arguments, add the recorder only on record:=true, and end the launch when a node exits.
"""
import importlib.util
import py_compile
from pathlib import Path

import pytest
import yaml

from qpicar_ros.core import graphs
from qpicar_ros.ros import launch_files, launcher

LAUNCH_DIR = Path(__file__).resolve().parents[1] / "launch"
FILES = {"sim_train.launch.py": "sim", "sim_eval.launch.py": "eval", "car.launch.py": "car"}


def description_of(file_name: str):
    spec = importlib.util.spec_from_file_location(file_name.replace(".", "_"), LAUNCH_DIR / file_name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def launched(file_name: str, configurations: dict, argv=()):
    """What `ros2 launch FILE argv` would start: {node name: (namespace, parameters, Node)}, and the exit handlers.

    Every action is visited as launch visits it, except that each Node has its substitutions performed
    (its command line made) instead of being started."""
    from launch.actions import RegisterEventHandler
    from launch.substitutions import TextSubstitution
    from launch.utilities import perform_substitutions
    from launch_ros.actions import Node

    from launch import LaunchContext

    context = LaunchContext(argv=list(argv))
    context.launch_configurations.update(configurations)
    started, handlers = {}, []

    def walk(entities):
        for entity in entities:
            if isinstance(entity, Node):
                if entity.condition is None or entity.condition.evaluate(context):
                    entity._perform_substitutions(context)
                    # Text parts only: the executable's path would need the ament index.
                    texts = [part[0].text if isinstance(part[0], TextSubstitution) else None for part in entity.cmd]
                    params_file = perform_substitutions(context, entity.cmd[texts.index("--params-file") + 1])
                    parameters = yaml.safe_load(Path(params_file).read_text())["/**"]["ros__parameters"]
                    started[entity.node_name.rpartition("/")[2]] = (entity.expanded_node_namespace, parameters,
                                                                    entity)
                continue
            if isinstance(entity, RegisterEventHandler):
                handlers.append(entity.event_handler)
            walk(entity.visit(context) or [])

    walk(description_of(file_name).entities)
    return started, handlers


@pytest.fixture(autouse=True)
def _launch(tmp_path, monkeypatch):
    pytest.importorskip("launch_ros")
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the params files
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)


def test_every_launch_file_compiles():
    assert {p.name for p in LAUNCH_DIR.glob("*.launch.py")} == set(FILES)
    for name in FILES:
        py_compile.compile(str(LAUNCH_DIR / name), doraise=True)


@pytest.mark.parametrize("file_name", sorted(FILES))
def test_launch_file_shows_its_graph_from_graphs_py(file_name):
    graph = graphs.graph(FILES[file_name])
    declared = {a.name: a.default_value for a in description_of(file_name).get_launch_arguments()}
    assert set(declared) == set(launch_files.launch_arguments(graph + (graphs.RECORDER,)))
    assert all(len(default) == 1 and default[0].text == "" for default in declared.values())  # empty: not given
    nodes, handlers = launched(file_name, {})
    assert list(nodes) == [s.name for s in graph]
    assert len(handlers) == len(graph) + 1  # one for each node, the recorder's included
    for spec in graph:
        namespace, parameters, node = nodes[spec.name]
        assert (node.node_package, node.node_executable) == ("qpicar_ros", spec.executable)
        assert spec.executable in launcher.executables()
        assert (graphs.config_dir() / spec.config).is_file()
        assert namespace == "/"
        assert parameters == launch_files.carried(graphs.node_parameters(spec))
    recorded, _ = launched(file_name, {"record": "true"})
    assert list(recorded) == [s.name for s in graph] + ["recorder"]
    if file_name != "car.launch.py":  # the lockstep sim holds tick 0 for the recorder, as `qpicar launch`'s
        assert recorded["sim"][1]["hold_for_recorder"] is True


def test_namespace_and_parameter_arguments_reach_the_nodes():
    nodes, _ = launched(
        "sim_eval.launch.py",
        {"namespace": "/car1", "agent.checkpoint": "/tmp/q.npz", "seed": "4", "some_other_launch_config": "x"},
    )
    assert {namespace for namespace, *_ in nodes.values()} == {"/car1"}
    agent, sim = nodes["agent"][1], nodes["sim"][1]
    assert agent["checkpoint"] == "/tmp/q.npz" and agent["learn"] is False and agent["seed"] == 4
    assert sim["seed"] == 4 and sim["mode"] == "lockstep"
    assert "some_other_launch_config" not in agent


def test_an_unknown_command_line_argument_stops_the_launch_with_qpicar_launchs_message():
    with pytest.raises(ValueError, match="unknown parameter 'sed'"):
        launched("sim_train.launch.py", {"sed": "1"}, argv=["sed:=1"])


def test_a_launch_file_whose_nodes_are_not_its_graph_is_refused():
    from launch_ros.actions import Node

    with pytest.raises(ValueError, match="not graph 'car'"):
        launch_files.graph_launch_description("car", [], [Node(package="qpicar_ros", executable="sim")])


@pytest.mark.parametrize("file_name", sorted(FILES))
def test_a_node_exit_ends_the_launch_and_fails_it_unless_clean(file_name):
    from launch.events.process import ProcessExited

    from launch import LaunchContext

    nodes, handlers = launched(file_name, {"record": "true"})
    for handler, (name, (_, _, node)) in zip(handlers, nodes.items(), strict=True):
        def exited(code, node=node, name=name):
            return ProcessExited(returncode=code, action=node, name=name, cmd=[], cwd=None, env=None, pid=1)

        assert [h.matches(exited(0)) for h in handlers].count(True) == 1 and handler.matches(exited(0))
        assert [type(a).__name__ for a in handler.handle(exited(0), LaunchContext())] == ["Shutdown"]
        for code in (1, -15):  # died, or had to be sent SIGTERM
            with pytest.raises(launch_files.NodeFailed, match=f"node {name} exited with code {code}"):
                handler.handle(exited(code), LaunchContext())


@pytest.mark.parametrize("graph", sorted(graphs.GRAPHS))
def test_what_is_not_passed_on_is_left_to_the_nodes_declared_default(graph):
    # launch_ros refuses [] and None (the TypeError of issue 22); the node's default must mean the same.
    from test_params import node_specs

    left_out = {}
    for spec in graphs.graph(graph) + (graphs.RECORDER,):
        values = graphs.node_parameters(spec)
        sent = launch_files.carried(values)
        assert all(value is not None and value != [] for value in sent.values())
        declared = node_specs(spec.executable)
        for name in set(values) - set(sent):
            left_out[f"{spec.name}.{name}"] = declared[name].default
    assert all(default in ([], (), None) for default in left_out.values()), left_out
    if graph != "car":  # the sim's fidelity fields: [] is "the profile's value"
        assert len([n for n in left_out if n.startswith("sim.")]) >= 16, left_out
