"""`qpicar echo`, `qpicar topics` and `qpicar run` against the real sim node, started as its own process."""
import csv
import io
import math
import signal
import subprocess
import sys

import pytest
import yaml
from cli_helpers import receive_one_in, until_discovered
from sensor_msgs.msg import Range
from std_msgs.msg import Int32MultiArray, MultiArrayDimension

from qpicar_ros.cli.commands.echo import flatten, to_plain, to_yaml
from qpicar_ros.cli.main import main as qpicar
from qpicar_ros.core import graphs
from qpicar_ros.core.layout import SONARS
from qpicar_ros.ros import launcher, ros_env

# The sim on its own, in real time (its config's default), so it publishes without a driver.
SIM = graphs.NodeSpec("sim", "sim", "sim.yaml", {"real_time_factor": 4.0})


@pytest.fixture(scope="module")
def sim_process():
    g = launcher.launch_graph([SIM], output=None)
    yield g
    g.stop(timeout=5.0)
    assert g.returncodes == {"sim": 0}


def test_echo_once_prints_a_range_of_the_sim_in_ros2_topic_echo_layout(sim_process, capsys):
    assert qpicar(["echo", "sonar/front", "--once", "--wait", "20"]) == 0
    out = capsys.readouterr().out
    assert out.endswith("---\n") and out.count("---\n") == 1
    msg = yaml.safe_load(out.split("---\n")[0])
    assert list(msg) == ["header", "radiation_type", "field_of_view", "min_range", "max_range", "range", "variance"]
    assert msg["header"]["frame_id"] == "sonar_front_link"
    assert msg["radiation_type"] == Range.ULTRASOUND
    assert msg["min_range"] <= msg["range"] <= msg["max_range"] or math.isinf(msg["range"])


def test_echo_csv_prints_a_header_and_one_row_per_message(sim_process, capsys):
    assert qpicar(["echo", "/sonar/rear", "--once", "--csv", "--wait", "20"]) == 0
    rows = list(csv.reader(io.StringIO(capsys.readouterr().out)))
    assert rows[0][:3] == ["header.stamp.sec", "header.stamp.nanosec", "header.frame_id"]
    assert len(rows) == 2 and len(rows[1]) == len(rows[0])
    assert dict(zip(rows[0], rows[1], strict=True))["header.frame_id"] == "sonar_rear_link"


def test_echo_of_a_topic_nobody_publishes_fails_after_the_discovery_wait(sim_process, capsys):
    # The error lists the topics the command discovered: waits grow until the sim's are among them (a fresh
    # node on a loaded 2-core machine took more than 0.5 s).
    def echo_ghost(wait):
        return qpicar(["echo", "sonar/ghost", "--wait", str(wait)]), capsys.readouterr().err

    code, err = until_discovered(echo_ghost, lambda result: "/sonar/front" in result[1])
    assert code == 1
    assert "topic /sonar/ghost does not exist" in err and "/sonar/front" in err


def test_topics_lists_the_six_sonars_with_type_publisher_and_rate(sim_process, capsys):
    def topics(wait):
        code = qpicar(["topics", "--wait", str(wait), "--duration", "2"])
        return code, {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()}

    expected = ["/clock", *(f"/{sonar.topic}" for sonar in SONARS)]
    code, lines = until_discovered(topics, lambda result: all(topic in result[1] for topic in expected))
    assert code == 0
    for sonar in SONARS:
        topic, type_, pubs, _, _, _, rate, unit = lines[f"/{sonar.topic}"]
        assert type_ == "[sensor_msgs/msg/Range]" and pubs == "1" and unit == "Hz"
        # 4 control periods of 0.25 s per wall second at real_time_factor 4 -> 16 Hz; a loaded machine runs slower.
        assert 2.0 < float(rate) < 20.0
    assert "/clock" in lines


def test_run_starts_the_installed_executable_with_ros_args_and_ends_on_sigint():
    # In a domain of its own: the module's sim_process ticks /clock in the test's domain, and a second sim there
    # refuses to start (SimNode.check_start), as it should.
    env = ros_env.isolated_env()
    proc = subprocess.Popen(
        [sys.executable, "-m", "qpicar_ros.cli", "run", "sim", "--ros-args", "-r", "__ns:=/run_test",
         "-p", "real_time_factor:=4.0"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )
    try:
        assert receive_one_in(env, Range, "/run_test/sonar/left", proc=proc).header.frame_id == "sonar_left_link"
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=15.0)
    assert proc.returncode == 0, out  # exec'd: the node's own clean exit code


def test_run_of_an_unknown_executable_lists_the_known_ones(capsys):
    assert qpicar(["run", "simulator"]) == 1
    err = capsys.readouterr().err
    assert "no executable 'simulator'" in err and "sim" in err and "agent" in err


def test_yaml_and_csv_formatting_of_a_labelled_multi_array_and_special_floats():
    msg = Int32MultiArray(data=[2, -1, 0])
    msg.layout.dim.append(MultiArrayDimension(label="a,b,c", size=3, stride=3))
    assert to_yaml(msg) == (
        "layout:\n  dim:\n  - label: a,b,c\n    size: 3\n    stride: 3\n  data_offset: 0\ndata:\n- 2\n- -1\n- 0\n"
    )
    assert flatten(to_plain(msg))[-3:] == [("data.0", 2), ("data.1", -1), ("data.2", 0)]
    far = Range(range=math.inf, min_range=-math.inf)
    text = to_yaml(far)
    assert "range: .inf" in text and "min_range: -.inf" in text


def test_topics_on_an_empty_graph_says_so_and_fails(monkeypatch, capsys):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_env.claim_domain_id()))  # a domain nobody publishes in
    assert qpicar(["topics", "--wait", "0.5", "--duration", "0"]) == 1
    assert "no topics found" in capsys.readouterr().err
