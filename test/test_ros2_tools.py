"""The package under the real ROS 2 Jazzy tools, used as a user uses them (issue 22): colcon build into a
workspace outside the checkout, `ros2 launch` of each launch file, `ros2 run` of each node with its defaults,
`ros2 param get/set`, `ros2 topic echo --once`, `--show-args`.

Needs the ros2 CLI in this venv (`../shared/ros2-cli-wheels/install.sh .venv`; scripts/test.sh runs it when the
wheels are there). Without it every test here skips, unless QPICAR_REQUIRE_ROS2=1 (.ci/run sets it): then a
missing ros2 fails them, so CI cannot pass by skipping this stage.

Every process is started in a session of its own and stopped as a terminal's Ctrl-C stops it: SIGINT to its
whole process group, so each node gets the terminal's SIGINT and then the one `ros2 launch` / `ros2 run` sends.
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import Watched, receive_one
from colcon_ws import sourced_env
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from std_msgs.msg import Int32MultiArray

from qpicar_ros.core import graphs
from qpicar_ros.learning import checkpoint
from qpicar_ros.ros import launch_files

VENV_BIN = Path(sys.executable).parent
ROS2 = shutil.which("ros2", path=str(VENV_BIN))
REQUIRED = os.environ.get("QPICAR_REQUIRE_ROS2") == "1"
LAUNCH_FILES = {"sim_train.launch.py": "sim", "sim_eval.launch.py": "eval", "car.launch.py": "car"}
UP_TIMEOUT = 120.0  # s: a DQN agent imports torch (seconds), on 2 cores shared with other work
STOP_TIMEOUT = 30.0  # s: ros2 launch escalates to SIGTERM after 5 s and SIGKILL after 10 s


@pytest.fixture(scope="module")
def ros2_env(colcon_install_or_skip, tmp_path_factory):
    """The environment of a shell that sourced the workspace, with launch's and the nodes' files in scratch."""
    scratch = tmp_path_factory.mktemp("ros2_tools")
    env = sourced_env(colcon_install_or_skip)
    for name, folder in (("ROS_LOG_DIR", "log"), ("TMPDIR", "tmp"), ("QPICAR_DATA_DIR", "data")):
        (scratch / folder).mkdir()
        env[name] = str(scratch / folder)
    env["PATH"] = os.pathsep.join([str(VENV_BIN), env.get("PATH", "")])
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="module")
def colcon_install_or_skip(request):
    if ROS2 is None:
        why = f"no ros2 CLI in {VENV_BIN} (../shared/ros2-cli-wheels/install.sh .venv)"
        if REQUIRED:
            pytest.fail(f"{why}, and QPICAR_REQUIRE_ROS2=1: this stage must run")
        pytest.skip(why)
    return request.getfixturevalue("colcon_install")


def ros2(env, *args, timeout=60.0) -> subprocess.CompletedProcess:
    return subprocess.run([ROS2, *args], env=env, capture_output=True, text=True, timeout=timeout)


def started(env, *args) -> Watched:
    return Watched([ROS2, *args], env, start_new_session=True)


def ctrl_c(proc: Watched) -> int | None:
    """A terminal's Ctrl-C: SIGINT to the whole process group; the exit code (None: it had to be killed)."""
    return proc.stop(signal.SIGINT, STOP_TIMEOUT, group=True)


def wait_for_nodes(executor, spin_until, names, proc: Watched, timeout=UP_TIMEOUT) -> set:
    """The node names of `names` that a probe on the test executor discovers within `timeout` s, or before the
    process `proc` that should start them ends."""
    probe = Node("tools_probe", context=executor.context)
    executor.add_node(probe)
    try:
        spin_until(lambda: set(names) <= set(probe.get_node_names()) or proc.proc.poll() is not None, timeout=timeout)
        return set(names) & set(probe.get_node_names())
    finally:
        executor.remove_node(probe)
        probe.destroy_node()


# --- ros2 launch ... --show-args ----------------------------------------------------------------------------------
@pytest.mark.parametrize("file_name", sorted(LAUNCH_FILES))
def test_show_args_lists_every_argument_of_the_graph(ros2_env, file_name):
    out = ros2(ros2_env, "launch", "qpicar_ros", file_name, "--show-args")
    assert out.returncode == 0, out.stdout + out.stderr
    shown = set(re.findall(r"^\s*'([^']+)':", out.stdout, re.MULTILINE))
    declared = launch_files.launch_arguments(graphs.graph(LAUNCH_FILES[file_name]) + (graphs.RECORDER,))
    assert shown == set(declared), sorted(shown ^ set(declared))
    assert {"namespace", "record", "seed"} <= shown


# --- ros2 launch: up, a /state and a cmd_vel, Ctrl-C a clean stop that keeps every episode ------------------------
LAUNCHES = {
    # launch file: (extra arguments, the cmd_vel type of its graph)
    "sim_train.launch.py": (["agent.algorithm:=dqn", "seed:=1"], TwistStamped),
    "sim_eval.launch.py": ([], TwistStamped),
    "car.launch.py": (["hardware.use_fake_devices:=true"], Twist),
}


@pytest.mark.parametrize("file_name", sorted(LAUNCHES))
def test_launch_file_runs_its_graph_and_ctrl_c_stops_every_node_cleanly(ros2_env, file_name, tmp_path, executor,
                                                                        spin_until):
    extra, cmd_type = LAUNCHES[file_name]
    data = tmp_path / "data"
    files = [f"agent.checkpoint:={data}/agent.pt" if "dqn" in " ".join(extra) else f"agent.checkpoint:={data}/q.npz",
             f"recovery.crash_log:={data}/crash_log.csv"]
    # --noninteractive, as launch runs from a script or CI: on Ctrl-C it signals each node too, after the terminal.
    launch = started(ros2_env, "launch", "--noninteractive", "qpicar_ros", file_name, *extra, *files)
    specs = graphs.graph(LAUNCH_FILES[file_name])
    try:
        up = wait_for_nodes(executor, spin_until, [s.name for s in specs], launch)
        assert up == {s.name for s in specs}, launch.text
        receive_one(executor, spin_until, Int32MultiArray, "/state", timeout=UP_TIMEOUT)
        receive_one(executor, spin_until, cmd_type, "/cmd_vel", timeout=UP_TIMEOUT)
        if file_name == "sim_train.launch.py":  # something to save: a finished episode
            assert launch.wait_for("[agent]: episode 1:", UP_TIMEOUT), launch.text
    finally:
        code = ctrl_c(launch)
    text = launch.text
    assert code == 0, text
    for spec in specs:
        assert re.search(rf"\[{spec.name}-\d+\]: process has finished cleanly", text), f"{spec.name}\n{text}"
    assert "has died" not in text and "Traceback" not in text and "KeyboardInterrupt" not in text, text
    if file_name == "sim_train.launch.py":  # the agent got SIGINT twice: its final save still finished
        logged = max(int(n) for n in re.findall(r"\[agent\]: episode (\d+):", text))
        metadata, _ = checkpoint.load(data / "agent.pt")
        assert metadata["episode"] == logged, (metadata["episode"], logged)


def test_a_node_that_dies_fails_the_launch(ros2_env, tmp_path):
    # The hardware driver refuses to start (a channel the PCA9685 does not have): car.launch.py must not exit 0.
    launch = started(ros2_env, "launch", "qpicar_ros", "car.launch.py", "hardware.use_fake_devices:=true",
                     "hardware.motor_pwm_channels:=[4,99]", f"agent.checkpoint:={tmp_path}/q.npz",
                     f"recovery.crash_log:={tmp_path}/crash_log.csv")
    try:
        code = launch.proc.wait(UP_TIMEOUT)
    finally:
        ctrl_c(launch)
    assert code == 1, launch.text
    assert "node hardware exited with code 1: not a clean stop" in launch.text, launch.text


# --- ros2 run of each node with its defaults ----------------------------------------------------------------------
@pytest.mark.parametrize("executable", ["sim", "discretiser", "recovery", "agent", "hardware", "recorder"])
def test_ros2_run_starts_each_node_with_its_defaults_and_ctrl_c_stops_it(ros2_env, executable, executor,
                                                                         spin_until):
    node = started(ros2_env, "run", "qpicar_ros", executable)
    try:
        assert wait_for_nodes(executor, spin_until, [executable], node) == {executable}, node.text
    finally:
        code = ctrl_c(node)
    assert code == 0, node.text
    assert "Traceback" not in node.text and "refusing to start" not in node.text, node.text


# --- ros2 param, ros2 topic echo, against nodes started by ros2 run ----------------------------------------------
@pytest.fixture(scope="module")
def sim_and_discretiser(ros2_env):
    """`ros2 run` of the sim and of a discretiser on its clock (msg_notes/cli.md, the ROS route)."""
    sim = started(ros2_env, "run", "qpicar_ros", "sim")
    discretiser = started(ros2_env, "run", "qpicar_ros", "discretiser", "--ros-args", "-p", "use_sim_time:=true")
    yield sim, discretiser
    assert ctrl_c(discretiser) == 0, discretiser.text
    assert ctrl_c(sim) == 0, sim.text


def until_answered(env, *args, done=lambda out: out.returncode == 0, timeout=UP_TIMEOUT):
    """`ros2 *args` without the daemon (it would outlive the test) until `done(result)`, since each run discovers
    the nodes anew, which takes its time on a busy machine; the last result."""
    deadline = time.monotonic() + timeout
    while True:
        out = ros2(env, *args, "--no-daemon")
        if done(out) or time.monotonic() > deadline:
            return out


def test_ros2_param_get_and_set(ros2_env, sim_and_discretiser):
    out = until_answered(ros2_env, "param", "get", "/sim", "mode")
    assert out.returncode == 0 and out.stdout.strip() == "String value is: realtime", out.stdout + out.stderr
    out = until_answered(ros2_env, "param", "set", "/discretiser", "far_distance", "0.4")
    assert "Set parameter successful" in out.stdout, out.stdout + out.stderr
    out = until_answered(ros2_env, "param", "get", "/discretiser", "far_distance")
    assert out.stdout.strip() == "Double value is: 0.4", out.stdout + out.stderr
    out = until_answered(ros2_env, "param", "set", "/discretiser", "stale_timeout", "9.0",  # read-only
                         done=lambda out: "Setting parameter" in out.stdout + out.stderr)
    assert "Setting parameter failed: Trying to set a read-only parameter" in out.stderr, out.stdout + out.stderr
    out = until_answered(ros2_env, "param", "get", "/discretiser", "stale_timeout")
    assert out.stdout.strip() == "Double value is: 0.5", out.stdout + out.stderr


def test_ros2_topic_echo_once(ros2_env, sim_and_discretiser):
    out = until_answered(ros2_env, "topic", "echo", "--once", "/sonar/front", "sensor_msgs/msg/Range")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "frame_id: sonar_front_link" in out.stdout and "radiation_type: 0" in out.stdout, out.stdout
    out = until_answered(ros2_env, "topic", "echo", "--once", "/state", "std_msgs/msg/Int32MultiArray")
    assert out.returncode == 0 and "data:" in out.stdout, out.stdout + out.stderr  # the discretiser on /clock

