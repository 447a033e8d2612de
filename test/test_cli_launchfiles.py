"""launch/*.launch.py with launch and launch_ros replaced by recorders, so these run without the ROS 2 tools
(test_ros2_tools.py runs the files under the real ones).

What is checked is what could go wrong in our files: they compile, build the
nodes of the right graph from qpicar_ros/graphs.py with existing executables
and config files, honour the namespace and name:=value arguments, and end the
launch when a node exits.
"""
import importlib.util
import py_compile
import sys
import types
from pathlib import Path

import pytest

from qpicar_ros import graphs, launch_files, launcher

LAUNCH_DIR = Path(__file__).resolve().parents[1] / "launch"
FILES = {"sim_train.launch.py": "sim", "sim_eval.launch.py": "eval", "car.launch.py": "car"}


ACTIONS = ("DeclareLaunchArgument", "OpaqueFunction", "Shutdown")


class Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def fake_launch(monkeypatch):
    modules = {
        "launch": {"LaunchDescription": type("LaunchDescription", (Recorder,), {})},
        "launch.actions": {n: type(n, (Recorder,), {}) for n in ACTIONS},
        "launch_ros": {},
        "launch_ros.actions": {"Node": type("Node", (Recorder,), {})},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)


def nodes_of(path: Path, configurations: dict):
    spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    actions = description.args[0]
    declared = {a.args[0]: a.kwargs["default_value"] for a in actions if type(a).__name__ == "DeclareLaunchArgument"}
    opaque = next(a for a in actions if type(a).__name__ == "OpaqueFunction")
    context = types.SimpleNamespace(launch_configurations={**declared, **configurations})
    return declared, opaque.kwargs["function"](context)


def test_every_launch_file_compiles():
    assert {p.name for p in LAUNCH_DIR.glob("*.launch.py")} == set(FILES)
    for name in FILES:
        py_compile.compile(str(LAUNCH_DIR / name), doraise=True)


@pytest.mark.parametrize("file_name", sorted(FILES))
def test_launch_file_builds_its_graph_from_graphs_py(file_name, fake_launch):
    graph = graphs.graph(FILES[file_name])
    declared, nodes = nodes_of(LAUNCH_DIR / file_name, {})
    assert declared["namespace"] == "" and set(declared.values()) == {""}  # empty: each node keeps its config
    assert [n.kwargs["executable"] for n in nodes] == [s.executable for s in graph]
    _, recorded = nodes_of(LAUNCH_DIR / file_name, {"record": "true"})
    assert [n.kwargs["executable"] for n in recorded] == [s.executable for s in graph] + ["recorder"]
    assert set(n.kwargs["executable"] for n in nodes) <= set(launcher.executables())
    for node, spec in zip(nodes, graph, strict=True):
        assert (graphs.config_dir() / spec.config).is_file()
        assert node.kwargs["package"] == "qpicar_ros" and node.kwargs["name"] == spec.name
        assert node.kwargs["namespace"] == ""
        assert node.kwargs["parameters"] == [launch_files.carried(graphs.node_parameters(spec))]
        assert_exit_ends_the_launch_and_fails_unless_clean(node.kwargs["on_exit"], spec.name)


def assert_exit_ends_the_launch_and_fails_unless_clean(on_exit, name):
    clean = on_exit(types.SimpleNamespace(returncode=0), None)
    assert [type(a).__name__ for a in clean] == ["Shutdown"]
    for code in (1, -15):  # died, or had to be sent SIGTERM
        with pytest.raises(launch_files.NodeFailed, match=f"node {name} exited with code {code}"):
            on_exit(types.SimpleNamespace(returncode=code), None)


def test_namespace_and_parameter_arguments_reach_the_nodes(fake_launch):
    _, nodes = nodes_of(
        LAUNCH_DIR / "sim_eval.launch.py",
        {"namespace": "/car1", "agent.checkpoint": "/tmp/q.npz", "seed": "4", "some_other_launch_config": "x"},
    )
    by_name = {n.kwargs["name"]: n.kwargs for n in nodes}
    assert all(kw["namespace"] == "/car1" for kw in by_name.values())
    agent = by_name["agent"]["parameters"][0]
    assert agent["checkpoint"] == "/tmp/q.npz" and agent["learn"] is False and agent["seed"] == 4
    assert by_name["sim"]["parameters"][0]["seed"] == 4
    assert by_name["sim"]["parameters"][0]["mode"] == "lockstep"
    assert "some_other_launch_config" not in agent


@pytest.mark.parametrize("graph", sorted(graphs.GRAPHS))
def test_what_launch_ros_cannot_carry_is_left_to_the_nodes_declared_default(graph):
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
