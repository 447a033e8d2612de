"""`qpicar calibrate`: recordings made by the simulator itself with known sensor parameters (an in-process
lockstep run: the car stands still, then drives a full-lock circle) come back within the tolerances below, and
the profile it writes is taken by the sim node as it is. msg_notes/sim.md, "Calibration from a recording"."""
import math

import pytest
import yaml
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from sim_from_files import sim_node_from

from qpicar_ros.cli.main import main as qpicar
from qpicar_ros.core.layout import CMD_VEL_TOPIC, ODOM_TOPIC, SONARS
from qpicar_ros.recording.subscriber import TopicRecorder
from qpicar_ros.recording.writer import McapRecording
from sim_bridge.calibrate_recording import SonarRecording, estimate, profile_yaml, read_sonars, spurious_runs
from sim_bridge.fidelity import CAR
from sim_bridge.sim_node import SENSOR_QOS, SimNode

STAND, DRIVE = 150, 250  # ticks standing still, then driving (0.25 s each: 100 s of simulated time)
KNOWN = {"sonar_noise_std": 0.02, "sensing_dropout": 0.08, "sensing_crosstalk_probability": 0.05,
         "sensing_ping_period": 0.06}
# The stated tolerances (msg_notes/sim.md): noise within 20 % of the true std; dropout and spurious-echo rates
# within 0.03 and 0.025 absolute (about 3 binomial standard errors for ~2000 readings); ping period within 10 %.
TOLERANCE = {"sonar_noise_std": 0.2 * 0.02, "sensing_dropout": 0.03, "sensing_crosstalk_probability": 0.025,
             "sensing_ping_period": 0.1 * 0.06}
TOPICS = [*[s.topic for s in SONARS], ODOM_TOPIC, CMD_VEL_TOPIC]


class StandThenCircle(Node):
    """Answers each odometry with one command: `stand` ticks of zero, then `drive` ticks forward at full lock."""

    def __init__(self, context, stand: int, drive: int):
        super().__init__("responder", context=context)
        self.stand, self.total, self.sent = stand, stand + drive, 0
        self.pub = self.create_publisher(Twist, CMD_VEL_TOPIC, SENSOR_QOS)
        self.create_subscription(Odometry, ODOM_TOPIC, lambda _: self.send(), SENSOR_QOS)

    def send(self) -> None:
        if self.sent < self.total:
            msg = Twist()
            if self.sent >= self.stand:
                msg.linear.x, msg.angular.z = 0.25, 5.0  # clipped to full lock: a circle of ~0.25 m radius
            self.sent += 1
            self.pub.publish(msg)


def record_known_run(ros_context, executor, spin_until, path, seed: int, stand: int = STAND, drive: int = DRIVE,
                     topics=TOPICS) -> None:
    """A lockstep run of the sim with the KNOWN sensor parameters, `topics` recorded to `path`."""
    overrides = [Parameter("mode", value="lockstep"), Parameter("lockstep_timeout", value=30.0),
                 Parameter("seed", value=seed), Parameter("actuation_yaw_rate_noise_std", value=0.0),
                 *[Parameter(k, value=v) for k, v in KNOWN.items()]]
    sim = SimNode(context=ros_context, parameter_overrides=overrides)
    node = Node("recorder", context=ros_context)
    recording = McapRecording(path)
    recorder = TopicRecorder(node, recording, topics=topics)
    responder = StandThenCircle(ros_context, stand, drive)
    for n in (sim, node, responder):
        executor.add_node(n)
    listeners = 1 + (ODOM_TOPIC in topics), 1 + (CMD_VEL_TOPIC in topics)
    assert spin_until(lambda: len(recorder.topics) == len(topics) and (sim.count_subscribers(ODOM_TOPIC),
                      responder.pub.get_subscription_count()) == listeners, timeout=20.0)
    responder.send()
    sonars = [recording.channels[f"/{s.topic}"] for s in SONARS]
    assert spin_until(lambda: all(recording.counts[c] == stand + drive for c in sonars), timeout=60.0)
    recording.close()


@pytest.mark.parametrize("seed", [1, 2])
def test_calibration_recovers_the_known_sensor_parameters(ros_context, executor, spin_until, tmp_path, seed):
    path = tmp_path / "known.mcap"
    record_known_run(ros_context, executor, spin_until, path, seed)
    sonars = read_sonars(path)
    assert sonars.motion_source == ODOM_TOPIC and {len(r) for r in sonars.readings.values()} == {STAND + DRIVE}
    est = estimate([sonars])
    got = {"sonar_noise_std": est.noise_std, "sensing_dropout": est.dropout,
           "sensing_crosstalk_probability": est.crosstalk, "sensing_ping_period": est.ping_period}
    print(seed, got, est)
    for key, value in got.items():
        assert value is not None and abs(value - KNOWN[key]) <= TOLERANCE[key], (key, value, KNOWN[key])
    assert est.noise_readings >= 500 and est.whole_cm  # the car profile's integer cm

    out = tmp_path / "profile.yaml"
    assert qpicar(["calibrate", str(path), "-o", str(out)]) == 0
    text = out.read_text()
    assert f"({est.readings} sonar readings)" in text and "left at the car profile's value" in text
    assert qpicar(["calibrate", str(path), "-o", str(out)]) == 1 and out.read_text() == text  # never overwritten
    written = yaml.safe_load(text)["sim"]["ros__parameters"]
    assert written["sensing_ping_period"] == pytest.approx(est.ping_period, abs=1e-4)

    # The sim node takes the file as it is, after config/sim.yaml.
    with sim_node_from(out) as node:
        cfg = node.world.config
        assert cfg.sonar_noise_std == written["sonar_noise_std"] and cfg.sonar_dropout == 0.0
        sensing = cfg.fidelity.sensing
        assert (sensing.dropout, sensing.crosstalk_probability, sensing.ping_period) == (
            written["sensing_dropout"], written["sensing_crosstalk_probability"], written["sensing_ping_period"])
        assert cfg.fidelity.actuation == CAR.actuation  # left at the car profile's


def test_a_recording_of_the_sonars_alone_gives_the_noise_only_when_said_to_be_standing(
        ros_context, executor, spin_until, tmp_path, capsys):
    path = tmp_path / "stand.mcap"
    record_known_run(ros_context, executor, spin_until, path, 3, stand=STAND, drive=0,
                     topics=[s.topic for s in SONARS])
    assert qpicar(["calibrate", str(path)]) == 0  # no sim/odom, no cmd_vel: no standing stretch known
    unknown = capsys.readouterr().out
    assert "# sonar_noise_std: not estimated" in unknown and "sonar_noise_std:" not in unknown.split("sim:")[1]
    assert qpicar(["calibrate", "--standing", str(path)]) == 0
    printed = capsys.readouterr().out
    noise = yaml.safe_load(printed)["sim"]["ros__parameters"]["sonar_noise_std"]
    assert abs(noise - KNOWN["sonar_noise_std"]) <= TOLERANCE["sonar_noise_std"]
    assert "stand.mcap (standing)" in printed
    # Each reading carries its capture time (a held one repeats it): the pings show in the stamps, moving or not.
    period = yaml.safe_load(printed)["sim"]["ros__parameters"]["sensing_ping_period"]
    assert abs(period - KNOWN["sensing_ping_period"]) <= TOLERANCE["sensing_ping_period"]
    assert est_from(path, standing=True).cycle_from == "capture stamps"
    assert qpicar(["calibrate"]) == 1 and "no recording given" in capsys.readouterr().err


def est_from(path, standing=False):
    return estimate([read_sonars(path, standing=standing)])


def test_a_standing_recording_stamped_per_tick_does_not_tell_the_ping_period():
    """A driver that stamps every reading with the poll's time: a held reading shows only as an unchanged value,
    and while the car stands still an unchanged value is no held ping."""
    front = [(0.25 * k, 0.50 + 0.01 * (k // 2)) for k in range(40)]  # changes every other tick, stamps all new
    est = estimate([SonarRecording(readings={"front": front}, standing=True)])
    assert est.ping_period is None
    assert "# sensing_ping_period: not estimated" in profile_yaml(est, ["stand.mcap"])  # never moved


def test_spurious_readings_are_isolated_runs_far_below_both_far_neighbours():
    nan, inf = math.nan, math.inf
    values = [0.6, 0.6, 0.12, 0.12, 0.61, nan, 0.6, inf, 0.62, 0.25, 0.2, 0.1, 0.5, 0.59]
    spurious, eligible = spurious_runs(values)
    assert spurious == {2, 3}  # one held ping (two readings); the approach 0.25, 0.2, 0.1 is no spurious echo
    assert eligible == 2 + 1 + 1  # the held 0.12, the 0.6 between 0.61 and 0.62, the inf between 0.6 and 0.62
