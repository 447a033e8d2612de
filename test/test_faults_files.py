"""Fault injection, in process: damaged files and parameters that would break the graph (issue 13; msg_notes/faults.md).

Each test injects one fault the issue found and asserts the safe outcome: the file is refused with one
line naming it and the field, nothing on disk is lost or changed, the car is stopped.
"""
import errno
import math
import os
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import torch

from qpicar_ros.core import crashlog, unsaved
from qpicar_ros.core.atomic_io import append_line_durable
from qpicar_ros.core.crashlog import CrashLogError, CrashLogWriteError, CrashLogWriter, read_crash_log
from qpicar_ros.hardware.config import HardwareConfig, fake_devices, make_driver
from qpicar_ros.hardware.drive import SpeedMapping
from qpicar_ros.hardware.pca9685 import ChannelError
from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.checkpoint import CheckpointError
from sim_bridge.world import grouped_obstacles

ROOT = Path(__file__).resolve().parents[1]
STATES = [(2, 2, 2, 2, 2), (1, 1, 1, 1, 1), (0, 2, 1, 2, 0)]
CRASH = (2, -1, 2, 2, 2)
CONFIGS = {"qlearning": AgentConfig(algorithm="qlearning"), "dqn": AgentConfig(algorithm="dqn", learning_starts=20)}
KIND = {"qlearning": "qtable", "dqn": "dqn"}


def saved(tmp_path, algorithm: str) -> Path:
    core = AgentCore(CONFIGS[algorithm])
    for i in range(60):
        crash = i % 20 == 19
        core.act(CRASH if crash else STATES[i % len(STATES)], crash, now=i * 0.1)
    path = tmp_path / ("agent.npz" if algorithm == "qlearning" else "agent.pt")
    core.save(path)
    return path


def damage(path: Path, algorithm: str, metadata=None, payload=None) -> bytes:
    """Rewrite the checkpoint at `path` with changed metadata fields / payload; returns the damaged bytes."""
    meta, data = checkpoint._read(path)  # the raw contents, before any value check
    meta.update(metadata or {})
    if payload is not None:
        payload(data)
    checkpoint.save(path, KIND[algorithm], meta, data, overwrite=True)
    return path.read_bytes()


def refused(path: Path, algorithm: str) -> str:
    """The one-line refusal of loading `path`; the file must be left exactly as it was."""
    before = path.read_bytes()
    with pytest.raises(CheckpointError) as info:
        AgentCore.load(path, CONFIGS[algorithm])
    assert path.read_bytes() == before
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


# --- 6: checkpoint values ------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_q_table_with_nan_or_inf_is_refused_naming_the_field(tmp_path, value):
    path = saved(tmp_path, "qlearning")

    def poison(data):
        data["q"][3, 1] = value

    damage(path, "qlearning", payload=poison)
    assert "'q'" in refused(path, "qlearning") and "non-finite" in refused(path, "qlearning")


def test_nan_dqn_weights_are_refused_naming_the_tensor(tmp_path):
    path = saved(tmp_path, "dqn")
    name = next(iter(checkpoint._read(path)[1]["policy"]))

    def poison(data):
        data["policy"][name] = torch.full_like(data["policy"][name], math.nan)

    damage(path, "dqn", payload=poison)
    assert f"'policy.{name}'" in refused(path, "dqn")


def test_nan_in_the_dqn_optimizer_state_is_refused(tmp_path):
    path = saved(tmp_path, "dqn")

    def poison(data):
        data["optimizer"]["param_groups"][0]["lr"] = math.inf

    damage(path, "dqn", payload=poison)
    assert "'optimizer.param_groups.0.lr'" in refused(path, "dqn")


@pytest.mark.parametrize("algorithm", sorted(CONFIGS))
@pytest.mark.parametrize("field,value", [("episode", -1000), ("episode", 10**300), ("steps", -1),
                                         ("episode", 12.5), ("episode", "7"), ("learn_steps", True)])
def test_bad_counters_are_refused_naming_the_field(tmp_path, algorithm, field, value):
    path = saved(tmp_path, algorithm)
    damage(path, algorithm, metadata={field: value})
    assert f"'{field}'" in refused(path, algorithm)


def test_a_good_checkpoint_still_loads_and_a_large_but_possible_counter_too(tmp_path):
    path = saved(tmp_path, "qlearning")
    damage(path, "qlearning", metadata={"episode": checkpoint.MAX_COUNTER})
    core = AgentCore.load(path, CONFIGS["qlearning"])
    assert core.episode == checkpoint.MAX_COUNTER and 0.0 <= core.epsilon <= 1.0


# --- 8: a crash log whose last line has no newline --------------------------------------------------------------
def test_a_last_row_without_newline_is_not_glued_to_the_next(tmp_path):
    path = tmp_path / "crash_log.csv"
    CrashLogWriter(path).append(0.0, 20.0)
    path.write_text(path.read_text().rstrip("\n"))  # the fault: the newline of the last row is gone
    before = path.read_text()
    writer = CrashLogWriter(path)
    assert path.read_text() == before  # opening changes nothing
    writer.append(22.5, 30.0)
    rows = read_crash_log(path)  # before the fix: "1,0.000,20.000,20.0002,22.500,..." (7 fields) and a refusal
    assert [(r.episode, r.start_time, r.end_time) for r in rows] == [(1, 0.0, 20.0), (2, 22.5, 30.0)]
    assert path.read_text().startswith(before + "\n")
    assert CrashLogWriter(path).last_episode == 2


def test_a_header_without_newline_gets_its_first_row_on_a_line_of_its_own(tmp_path):
    path = tmp_path / "crash_log.csv"
    path.write_text(f"{crashlog.MAGIC}\n{crashlog.HEADER}")
    CrashLogWriter(path).append(1.0, 2.0)
    assert [r.episode for r in read_crash_log(path)] == [1]


def test_a_binary_crash_log_is_refused_in_one_line_naming_the_file(tmp_path):
    path = tmp_path / "crash_log.csv"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(CrashLogError) as info:
        CrashLogWriter(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    assert path.read_bytes() == bytes(range(256))


# --- 9: rows that cannot be written ------------------------------------------------------------------------------
def make_unwritable(path: Path) -> bytes:
    """The crash log's path becomes a directory (so any open for writing fails, even as root); returns the file."""
    content = path.read_bytes()
    path.unlink()
    path.mkdir()
    return content


def make_writable(path: Path, content: bytes) -> None:
    path.rmdir()
    path.write_bytes(content)


def test_rows_that_cannot_be_written_are_kept_counted_and_written_later(tmp_path):
    path = tmp_path / "crash_log.csv"
    writer = CrashLogWriter(path)
    writer.append(0.0, 1.0)
    content = make_unwritable(path)
    for start in (2.0, 4.0):
        with pytest.raises(CrashLogWriteError) as info:
            writer.append(start, start + 1.0)
        assert isinstance(info.value, OSError) and str(path) in str(info.value)
    assert (writer.pending_rows, writer.write_failures, writer.last_episode) == (2, 2, 3)
    assert str(path) in unsaved.pending()
    make_writable(path, content)
    writer.append(6.0, 7.0)  # the kept rows go first, in order
    assert [r.episode for r in read_crash_log(path)] == [1, 2, 3, 4]
    assert writer.pending_rows == 0 and writer.rows_written == 4 and str(path) not in unsaved.pending()


def test_flush_all_retries_kept_rows_at_exit(tmp_path):
    path = tmp_path / "crash_log.csv"
    writer = CrashLogWriter(path)
    content = make_unwritable(path)
    with pytest.raises(OSError):
        writer.append(0.0, 1.0)
    crashlog.flush_all()
    assert writer.pending_rows == 1 and str(path) in unsaved.pending()  # still failing: still marked
    make_writable(path, content)
    crashlog.flush_all()
    assert [r.episode for r in read_crash_log(path)] == [1] and str(path) not in unsaved.pending()


def test_a_short_write_is_undone_so_no_torn_row_stays(tmp_path, monkeypatch):
    path = tmp_path / "crash_log.csv"
    CrashLogWriter(path).append(0.0, 1.0)
    before = path.read_bytes()
    real_write = os.write
    monkeypatch.setattr(os, "write", lambda fd, data: real_write(fd, data[:5]))  # a full disk takes 5 bytes
    with pytest.raises(OSError) as info:
        append_line_durable(path, "2,1.000,2.000,1.000")
    assert info.value.errno == errno.ENOSPC
    assert path.read_bytes() == before


def test_a_failed_checkpoint_save_is_marked_unsaved(tmp_path):
    path = saved(tmp_path, "qlearning")
    core = AgentCore.load(path, CONFIGS["qlearning"])
    target = tmp_path / "blocked" / "agent.npz"
    target.parent.write_text("a file where the directory should be")
    with pytest.raises(OSError):
        core.save(target)
    assert str(target) in unsaved.pending()
    target.parent.unlink()
    core.save(target)
    assert str(target) not in unsaved.pending()


# --- 7: parameters that break the graph --------------------------------------------------------------------------
@pytest.mark.parametrize("flat,index", [([0.5, 0.5, math.nan], 2), ([0.5, 0.5, -0.1], 2), ([0.5, 0.5, 0.0], 2),
                                        ([0.1, 0.1, 0.2, math.inf, 0.0, 0.1], 3)])
def test_an_obstacle_with_nan_or_non_positive_radius_is_refused_naming_the_parameter(flat, index):
    with pytest.raises(ValueError) as info:
        grouped_obstacles("circle_obstacles", flat)
    assert f"circle_obstacles[{index}]" in str(info.value)
    assert grouped_obstacles("circle_obstacles", [0.5, 0.5, 0.1]) == ((0.5, 0.5, 0.1),)


def test_a_non_finite_segment_obstacle_is_refused():
    with pytest.raises(ValueError, match=r"segment_obstacles\[1\]"):
        grouped_obstacles("segment_obstacles", [0.0, math.nan, 1.0, 1.0])


@pytest.mark.parametrize("channels", [[4, 99], [-1, 5], [4, 16]])
def test_motor_channels_the_pca9685_does_not_have_are_refused_before_any_command(channels):
    config = HardwareConfig(motor_pwm_channels=channels, use_fake_devices=True)
    with pytest.raises(ChannelError, match="motor_pwm_channels: PCA9685 channel"):
        make_driver(config, fake_devices())


# --- 17: non-finite commands and the duty clamp -----------------------------------------------------------------
def test_non_finite_commands_are_counted_and_stop_the_car():
    config = HardwareConfig(use_fake_devices=True)
    devices = fake_devices()
    driver, _ = make_driver(config, devices)
    bus = devices.i2c_factory(config.i2c_bus)
    assert driver.command(0.25, 0.0, now=0.0) and driver.motors.duty > 0
    for i in range(80):
        assert driver.command(math.nan if i % 2 else 0.25, math.inf if i % 2 == 0 else 0.0, now=0.1) is False
    assert driver.non_finite_commands == 80 and driver.motors.duty == 0.0
    for channel in config.motor_pwm_channels:
        assert bus.counts(config.pca9685_address, channel)[2]  # FULL_OFF: the motors are off


def test_the_duty_is_clamped_to_the_configured_speed_not_to_full_pwm():
    speed = SpeedMapping(forward_speed=0.25, speed_scale=0.65)
    assert speed.duty(0.25) == pytest.approx(0.65)
    assert speed.duty(10.0) == pytest.approx(0.65) and speed.duty(-10.0) == pytest.approx(-0.65)


# --- 18: the fake devices need no hardware library --------------------------------------------------------------
def test_the_hardware_driver_on_fake_devices_imports_no_hardware_library(tmp_path):
    # A child interpreter where none of the four can be imported (the pip route's requirements.txt and the
    # documented ROS route install none of them; gpiozero's MockFactory used to be the fakes' pins).
    blocker = tmp_path / "blocked"
    for name in ("octasonic", "spidev", "smbus2", "gpiozero"):
        (blocker / name).mkdir(parents=True)
        (blocker / name / "__init__.py").write_text(f"raise ModuleNotFoundError('no module named {name}')\n")
    code = ("from qpicar_ros.hardware.config import HardwareConfig, devices_for, make_driver, make_poller\n"
            "c = HardwareConfig(use_fake_devices=True); d = devices_for(c)\n"
            "p = make_poller(c, d); print(sorted(p.poll(0.0))); make_driver(c, d)\n"
            "import qpicar_ros.nodes.hardware_node\n"
            "from qpicar_ros.cli.main import main; print('check', main(['hardware-check', '--fake', '--no-sweep']))\n")
    import subprocess

    env = dict(os.environ, PYTHONPATH=f"{blocker}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "front" in out.stdout and "check 0" in out.stdout, out.stdout  # qpicar hardware-check --fake


# --- 19: package.xml's rosdep keys --------------------------------------------------------------------------------
# Checked on 2026-12-16 against ros/rosdistro@8468e88 rosdep/base.yaml and rosdep/python.yaml (ubuntu noble);
# the ROS packages (rclpy, the messages, launch) are keys of the jazzy distribution itself.
ROSDEP_KEYS_NOBLE = {"python3-numpy", "python3-yaml", "python3-matplotlib", "python3-spidev-pip", "python3-smbus2",
                     "python3-gpiozero", "python3-pytest"}
ROS_PACKAGES = {"rclpy", "ament_index_python", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
                "geometry_msgs", "nav_msgs", "rosgraph_msgs", "diagnostic_msgs", "visualization_msgs", "tf2_msgs",
                "launch", "launch_ros"}


def test_package_xml_uses_only_rosdep_keys_that_exist_for_noble():
    root = ET.parse(ROOT / "package.xml").getroot()
    keys = {e.text for e in root if e.tag.endswith("depend")}
    assert keys <= ROSDEP_KEYS_NOBLE | ROS_PACKAGES, keys - ROSDEP_KEYS_NOBLE - ROS_PACKAGES
    assert not {"python3-torch-pip", "python3-pymunk-pip", "python3-spidev"} & keys
    readme = (ROOT / "README.md").read_text()
    assert "pip-only" in readme and "rosdep install" in readme


# --- 20: launch arguments ------------------------------------------------------------------------------------------
@pytest.fixture
def launch_walk(tmp_path, monkeypatch):
    """test_cli_launchfiles' walk of a launch file under the real launch, its params files in tmp_path."""
    pytest.importorskip("launch_ros")
    import tempfile

    import test_cli_launchfiles

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return test_cli_launchfiles


@pytest.mark.parametrize("name", ["sim_train.launch.py", "sim_eval.launch.py", "car.launch.py"])
def test_launch_files_declare_what_users_pass_with_descriptions(launch_walk, name):
    declared = {a.name: a.description for a in launch_walk.description_of(name).get_launch_arguments()}
    for argument in ("namespace", "seed", "algorithm", "checkpoint", "learn", "crash_log"):
        assert argument in declared and declared[argument], argument
    assert "agent" in declared["epsilon_start"] and "NODE.epsilon_start" in declared["epsilon_start"]


def test_an_unknown_launch_argument_is_refused_as_qpicar_launch_refuses_it(launch_walk, capsys):
    from qpicar_ros.cli.commands import launch as launch_command
    from qpicar_ros.core import graphs

    with pytest.raises(ValueError) as info:
        launch_walk.launched("sim_train.launch.py", {"sed": "1"}, argv=["sed:=1"])
    args = types.SimpleNamespace(graph="sim", assignments=["sed:=1"], dry_run=True, no_prefix=False, stop_timeout=1)
    assert launch_command.run(args) == 2
    assert str(info.value) in capsys.readouterr().err and "unknown parameter 'sed'" in str(info.value)
    # Known ones pass, empty declared ones keep each node's config value.
    started, _ = launch_walk.launched("sim_train.launch.py", {"seed": "3", "agent.algorithm": "dqn"},
                                      argv=["seed:=3", "agent.algorithm:=dqn"])
    nodes = {name: parameters for name, (_, parameters, _) in started.items()}
    agent_default = graphs.node_parameters(graphs.graph("sim")[3])
    assert nodes["agent"]["seed"] == 3 and nodes["sim"]["seed"] == 3 and nodes["agent"]["algorithm"] == "dqn"
    assert nodes["agent"]["checkpoint"] == agent_default["checkpoint"]  # declared but empty: not passed on
