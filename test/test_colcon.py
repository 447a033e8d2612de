"""`colcon build` installs the ros2 layout, and an installed executable runs the way `ros2 run` finds it."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import receive_one
from colcon_ws import REPO, sourced_env
from sensor_msgs.msg import Range

NODES = ("sim", "discretiser", "recovery", "agent", "hardware")


@pytest.fixture(scope="module")
def install(colcon_install):
    return colcon_install


def test_install_has_the_ros2_layout(install):
    for exe in (*NODES, "qpicar"):
        assert os.access(install / "lib" / "qpicar_ros" / exe, os.X_OK), exe
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / "qpicar_ros").is_file()
    assert (install / "share" / "qpicar_ros" / "package.xml").read_text() == (REPO / "package.xml").read_text()
    configs = {p.name for p in (REPO / "config").glob("*.yaml")}
    assert configs >= {f"{n}.yaml" for n in NODES}
    assert {p.name for p in (install / "share" / "qpicar_ros" / "config").glob("*.yaml")} == configs
    assert (install / "share" / "qpicar_ros" / "config" / "qpicar.rviz").is_file()
    launches = {p.name for p in (REPO / "launch").glob("*.launch.py")}
    assert launches == {"sim_train.launch.py", "sim_eval.launch.py", "car.launch.py"}
    assert {p.name for p in (install / "share" / "qpicar_ros" / "launch").glob("*.launch.py")} == launches


def test_installed_package_finds_its_executables_and_config_through_the_ament_index(install):
    probe = (
        "from ament_index_python.packages import get_package_prefix\n"
        "from qpicar_ros.core import graphs\n"
        "from qpicar_ros.ros import launcher\n"
        "print(get_package_prefix('qpicar_ros'))\n"
        "print(graphs.config_dir())\n"
        "print(launcher.executable_command('sim')[0])\n"
        "import sim_bridge.sim_node as m; print(m.__file__)\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], env=sourced_env(install), cwd=install,
                         capture_output=True, text=True, timeout=60, check=True).stdout.split()
    assert out == [
        str(install),
        str(install / "share" / "qpicar_ros" / "config"),
        str(install / "lib" / "qpicar_ros" / "sim"),
        out[3],
    ]
    assert out[3].startswith(str(install))  # the installed copy, not the source tree


def test_installed_sim_started_like_ros2_run_publishes(install, executor, spin_until, monkeypatch):
    from ament_index_python.packages import get_package_prefix

    monkeypatch.setenv("AMENT_PREFIX_PATH", str(install))
    exe = Path(get_package_prefix("qpicar_ros")) / "lib" / "qpicar_ros" / "sim"  # what ros2 run executes
    proc = subprocess.Popen(
        [str(exe), "--ros-args", "-r", "__ns:=/colcon", "-p", "real_time_factor:=4.0"],
        env=sourced_env(install), cwd=install, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        assert receive_one(executor, spin_until, Range, "/colcon/sonar/front").header.frame_id == "sonar_front_link"
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=15.0)
    assert proc.returncode == 0, out  # SIGTERM is a clean shutdown for every node (node_runner)
