"""The launcher (qpicar_ros/ros/launcher.py) and `qpicar launch`: graphs come up as processes and go away completely."""
import io
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import alive, qpicar_launch, receive_one, wait_gone
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import Range
from std_msgs.msg import Int32MultiArray

from qpicar_ros.cli.main import main as qpicar
from qpicar_ros.core import graphs
from qpicar_ros.ros import launcher

TALKER = str(Path(__file__).with_name("cli_nodes.py"))


def talker(name, **parameters):
    return graphs.NodeSpec(TALKER, name, None, parameters)


def read_pids(path: Path, timeout=10.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().endswith("\n"):
            return [int(p) for p in path.read_text().split() if p != "0"]
        time.sleep(0.05)
    raise AssertionError(f"{path} was never written")


def test_parameters_and_namespace_reach_the_node_and_stop_leaves_nothing(tmp_path, executor, spin_until):
    out = io.StringIO()
    pid_file = tmp_path / "pids"
    g = launcher.launch_graph(
        [talker("front_talker", spawn_child=True, pid_file=str(pid_file))],
        overrides={"front_talker": {"frame_id": "from_override"}},
        namespace="car1",
        output=out,
    )
    try:
        pids = read_pids(pid_file)
        assert len(pids) == 2  # the node and the child it spawned
        assert receive_one(executor, spin_until, Range, "/car1/sonar/front").header.frame_id == "from_override"
        assert g.alive() and g.running() == ["front_talker"]
    finally:
        codes = g.stop(timeout=5.0)
    assert codes == {"front_talker": 0}  # SIGINT: a clean rclpy shutdown, not a kill
    assert wait_gone(pids) == []
    assert "[front_talker] process started with pid" in out.getvalue()


def test_one_node_dying_stops_the_graph(tmp_path):
    out = io.StringIO()
    pid_file = tmp_path / "pids"
    g = launcher.launch_graph(
        [talker("steady", spawn_child=True, pid_file=str(pid_file)), talker("quitter", exit_after=0.5)],
        output=out,
    )
    pids = read_pids(pid_file)
    assert g.wait(timeout=20.0), out.getvalue()
    assert g.first_exit.name == "quitter"
    assert g.returncodes == {"steady": 0, "quitter": 3}
    assert wait_gone(pids) == []
    assert "[quitter] process has died" in out.getvalue()


def test_killed_supervisor_leaves_no_orphans(tmp_path):
    script = (
        "import sys, time\n"
        "from qpicar_ros.core import graphs\n"
        "from qpicar_ros.ros import launcher\n"
        f"g = launcher.launch_graph([graphs.NodeSpec({TALKER!r}, 'orphan', None, {{'pid_file': sys.argv[1]}})])\n"
        "time.sleep(60)\n"
    )
    pid_file = tmp_path / "pids"
    supervisor = subprocess.Popen([sys.executable, "-c", script, str(pid_file)], stdout=subprocess.DEVNULL)
    try:
        pids = read_pids(pid_file)
        assert all(alive(p) for p in pids)
    finally:
        supervisor.kill()  # SIGKILL: the supervisor cannot clean up; the kernel's PDEATHSIG must
        supervisor.wait()
    assert wait_gone(pids) == []


def test_unknown_executable_and_unknown_override_are_refused():
    with pytest.raises(launcher.UnknownExecutable, match="no executable 'nope'.*available: .*sim"):
        launcher.launch_graph([graphs.NodeSpec("nope", "nope")], output=None)
    with pytest.raises(ValueError, match="not in the graph: ghost"):
        launcher.launch_graph([talker("a")], overrides={"ghost": {"x": 1}}, output=None)


def test_every_graph_names_existing_executables_and_sets_use_sim_time_only_off_the_clock_source():
    known = launcher.executables()
    for name, specs in graphs.GRAPHS.items():
        assert {s.executable for s in specs} <= set(known), name
        for spec in specs:
            sim_time = graphs.node_parameters(spec).get("use_sim_time", False)
            assert sim_time == (name != "car" and spec.executable != "sim"), (name, spec.name)


def test_assignments_parse_per_node_global_and_launch_arguments():
    specs = (
        graphs.NodeSpec("sim", "sim", None, {"mode": "lockstep", "seed": 1}),
        graphs.NodeSpec("agent", "agent", None, {"seed": 1, "use_sim_time": True}),
    )
    per_node, launch_args = graphs.parse_assignments(
        ["seed:=7", "agent.learn:=false", "sim.rate:=2.5", "namespace:=/car1", "use_sim_time:=true"], specs
    )
    assert per_node == {
        "sim": {"seed": 7, "rate": 2.5},  # the clock source never gets use_sim_time from a global
        "agent": {"seed": 7, "learn": False, "use_sim_time": True},
    }
    assert launch_args == {"namespace": "/car1"}
    for bad, message in (
        ("seed=7", "expected name:=value"),
        (":=7", "expected name:=value"),
        ("sim.:=1", "no parameter name"),
        ("speling:=1", "unknown parameter 'speling'"),
        ("seed:=[1,", "bad value"),
    ):
        with pytest.raises(ValueError, match=message):
            graphs.parse_assignments([bad], specs)


def test_qpicar_launch_bad_syntax_and_unknown_graph_exit_with_usage_errors(capsys):
    assert qpicar(["launch", "sim", "seed=7"]) == 2
    assert "expected name:=value" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        qpicar(["launch", "moon"])
    assert e.value.code == 2
    assert "invalid choice: 'moon'" in capsys.readouterr().err


def test_qpicar_launch_dry_run_prints_every_node_command(capsys):
    assert qpicar(["launch", "--dry-run", "sim", "namespace:=/car1", "agent.seed:=5"]) == 0
    out = capsys.readouterr().out
    for spec in graphs.GRAPHS["sim"]:
        assert f"__node:={spec.name}" in out
    assert out.count("__ns:=/car1") == len(graphs.GRAPHS["sim"])
    assert "/car1/agent:\n  ros__parameters:" in out and "seed: 5" in out


@pytest.mark.parametrize("graph, arguments", [("sim", []), ("car", ["hardware.use_fake_devices:=true"])])
def test_qpicar_launch_brings_the_graph_up_and_ctrl_c_ends_every_process(graph, arguments, tmp_path, executor,
                                                                         spin_until):
    env = dict(os.environ, QPICAR_DATA_DIR=str(tmp_path))  # crash log and checkpoint out of the user's home
    with qpicar_launch([graph, *arguments], env) as (proc, lines):
        probe = Node("probe", context=executor.context)
        executor.add_node(probe)
        states, commands = [], []
        probe.create_subscription(Int32MultiArray, "state", states.append, 10)
        # The sim graph stamps its commands with the tick they answer (qpicar_ros/ros/cmd_vel.py); the car's are Twist.
        command_type = TwistStamped if graph == "sim" else Twist
        probe.create_subscription(command_type, "cmd_vel", commands.append, 10)
        # The graph works: the discretiser turns the sonars into states, the agent answers them (moving commands:
        # the discretiser's stops while a sonar is stale are zero). Three, so it has learned (and will save) a step.
        def driving(msg) -> bool:
            return (msg.twist if graph == "sim" else msg).linear.x > 0.0

        assert spin_until(lambda: len(states) > 20 and sum(map(driving, commands)) >= 3, timeout=30.0), "".join(lines)
        pids = [int(line.rsplit("[", 1)[1].rstrip("]\n")) for line in lines if "process started with pid [" in line]
        assert len(pids) == len(graphs.GRAPHS[graph]) and all(alive(p) for p in pids)
    assert proc.returncode == 0, "".join(lines)
    assert wait_gone(pids) == []
    assert any(line.startswith("[agent] [INFO]") for line in lines)  # node output, prefixed with its name
    # SIGINT reached the nodes as a clean shutdown: the agent saved its checkpoint on the way out.
    assert (tmp_path / "agent_qlearning.npz").is_file(), "".join(lines)


def test_config_sections_are_found_under_every_key_form_ros_accepts(tmp_path):
    spec = graphs.NodeSpec("sim", "x", "x.yaml")
    for key in ("x", "/x", "/**/x", "/**"):
        (tmp_path / "x.yaml").write_text(f"{key}:\n  ros__parameters:\n    rate: 7.0\n")
        assert graphs.config_parameters(spec, tmp_path) == {"rate": 7.0}, key
    (tmp_path / "x.yaml").write_text("other:\n  ros__parameters:\n    rate: 7.0\n")
    with pytest.raises(ValueError, match="no 'x: ros__parameters:' section"):
        graphs.config_parameters(spec, tmp_path)
    with pytest.raises(FileNotFoundError, match="config file of node 'x' not found"):
        graphs.config_parameters(graphs.NodeSpec("sim", "x", "missing.yaml"), tmp_path)


def test_qpicar_launch_exits_1_when_a_node_refuses_its_parameters(tmp_path):
    env = dict(os.environ, QPICAR_DATA_DIR=str(tmp_path))
    result = subprocess.run(
        [sys.executable, "-m", "qpicar_ros.cli", "launch", "sim", "sim.mode:=bogus"],
        env=env, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    assert "[sim] process has died" in result.stdout and "stopping the graph" in result.stdout
    assert "mode" in result.stdout  # the sim's own error, prefixed, says which parameter
