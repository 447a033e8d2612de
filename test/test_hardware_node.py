"""The hardware node on fake devices, over real DDS on an in-process executor."""
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, Vector3
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from qpicar_ros.core.layout import SONAR_BY_NAME, SONAR_SET_TOPIC, SONARS
from qpicar_ros.hardware.config import fake_devices
from qpicar_ros.hardware.fakes import FakeReadClock
from qpicar_ros.nodes import hardware_node
from qpicar_ros.nodes.hardware_node import QOS, HardwareNode
from qpicar_ros.ros.messages import decode_sonar_set, stamp_ns

ADDR = 0x40
DISTANCES = [31, 42, 53, 64, 75, 86, 0, 0]  # per Octasonic channel
STRAIGHT_COUNTS = round((600e-6 + 86.86 / 180 * 1800e-6) * 25e6 / 122)
FULL_DUTY = round(0.65 * 4095)


@pytest.fixture
def car(ros_context, executor):
    """(hardware node on fake devices, fake I2C bus, mock pins, fake SPI board, test node)."""
    devices = fake_devices(DISTANCES)
    node = HardwareNode(devices=devices, context=ros_context, parameter_overrides=[
        Parameter("poll_rate", value=50.0), Parameter("cmd_vel_timeout", value=0.3)])
    probe = Node("probe", context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    return node, devices.i2c_factory(1), devices.output_pin, devices.spi_factory(), probe


def _publish_twist(probe, spin_until, linear_x, angular_z=0.0):
    pub = probe.create_publisher(Twist, "cmd_vel", QOS)
    assert spin_until(lambda: pub.get_subscription_count() > 0)
    msg = Twist()
    msg.linear.x, msg.angular.z = linear_x, angular_z
    pub.publish(msg)
    return pub


def test_publishes_six_ranges_with_the_fake_distances(car, spin_until):
    node, _, _, _, probe = car
    got = {}
    for sonar in SONARS:
        probe.create_subscription(Range, sonar.topic, lambda m, n=sonar.name: got.setdefault(n, m), QOS)
    assert spin_until(lambda: len(got) == 6)
    for name, msg in got.items():
        sonar = SONAR_BY_NAME[name]
        assert msg.range == pytest.approx(DISTANCES[sonar.channel] / 100.0)
        assert msg.header.frame_id == sonar.frame_id
        assert msg.radiation_type == Range.ULTRASOUND
        assert msg.field_of_view == pytest.approx(0.5236, abs=1e-4)
        assert (msg.min_range, msg.max_range) == pytest.approx((0.02, 2.55))


def test_each_range_is_stamped_with_the_time_its_channel_was_read(ros_context, executor, spin_until):
    """The channels are read one after the other: each Range carries its channel's read time (a fake clock the
    fake board advances 1 ms per reading); the poll's sonar/set carries the poll's stamp and those six."""
    clock = FakeReadClock()
    node = HardwareNode(devices=fake_devices(DISTANCES, clock), read_clock=clock, context=ros_context,
                        parameter_overrides=[Parameter("poll_rate", value=50.0)])
    probe = Node("probe", context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    got, sets = {}, []
    for sonar in SONARS:
        probe.create_subscription(Range, sonar.topic, lambda m, n=sonar.name: got.setdefault(n, []).append(m), QOS)
    probe.create_subscription(Float64MultiArray, SONAR_SET_TOPIC, lambda m: sets.append(decode_sonar_set(m)), QOS)

    def first_polls_arrived():  # each of the first three polls' sets, and every Range it names
        return len(sets) >= 3 and all(any(stamp_ns(m) == capture for m in got.get(name, ()))
                                      for stamps in sets[:3] for name, capture in stamps.captures.items())

    assert spin_until(first_polls_arrived)
    for name, msgs in got.items():
        channel = SONAR_BY_NAME[name].channel
        assert all((channel, stamp_ns(msg)) in clock.reads for msg in msgs)  # the time this channel was read
    for stamps in sets[:3]:
        assert all((SONAR_BY_NAME[name].channel, c) in clock.reads for name, c in stamps.captures.items())
        assert len(set(stamps.captures.values())) == 6  # one after the other
        assert stamps.tick_ns >= max(stamps.captures.values())  # the poll's stamp, after its last read
    node.destroy_node()


def test_twist_produces_the_expected_register_writes(car, spin_until):
    node, bus, pins, _, probe = car
    assert bus.counts(ADDR, 0)[1] == STRAIGHT_COUNTS
    v, w = node.driver.car.action_twist(2)  # forward at full right
    _publish_twist(probe, spin_until, v, w)
    right_counts = round((600e-6 + (86.86 + 45.0) / 180 * 1800e-6) * 25e6 / 122)
    assert spin_until(lambda: bus.counts(ADDR, 0)[1] == right_counts)
    assert bus.counts(ADDR, 4) == (0, FULL_DUTY, False) and bus.counts(ADDR, 5) == (0, FULL_DUTY, False)
    assert pins.pin(17).state is False and pins.pin(27).state is False  # reversed kit: low = forward


def test_motors_stop_when_cmd_vel_stops(car, spin_until):
    node, bus, _, _, probe = car
    _publish_twist(probe, spin_until, 0.25)
    assert spin_until(lambda: bus.counts(ADDR, 4)[1] == FULL_DUTY)
    assert spin_until(lambda: bus.counts(ADDR, 4)[2], timeout=2.0)  # 0.3 s timeout: full-off
    assert node.driver.timeouts == 1


def test_timeout_fires_on_the_steady_clock_even_when_sim_time_stands_still(ros_context, executor, spin_until):
    devices = fake_devices()
    node = HardwareNode(devices=devices, context=ros_context, parameter_overrides=[
        Parameter("use_sim_time", value=True), Parameter("cmd_vel_timeout", value=0.2)])
    probe = Node("probe", context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    bus = devices.i2c_factory(1)
    fronts = []
    probe.create_subscription(Range, "sonar/front", fronts.append, QOS)
    _publish_twist(probe, spin_until, 0.25)  # nobody publishes /clock: ROS time stays at 0
    assert spin_until(lambda: bus.counts(ADDR, 4)[1] == FULL_DUTY)
    assert spin_until(lambda: bus.counts(ADDR, 4)[2], timeout=2.0)
    assert spin_until(lambda: fronts) and fronts[0].header.stamp.sec == 0  # stamped with (stopped) sim time


def test_emergency_stop_service_latches_until_reset(car, spin_until):
    node, bus, _, _, probe = car
    client = probe.create_client(SetBool, "hardware/emergency_stop")
    assert spin_until(client.service_is_ready)

    def call(engage):
        future = client.call_async(SetBool.Request(data=engage))
        assert spin_until(future.done)
        return future.result()

    pub = _publish_twist(probe, spin_until, 0.25)
    assert spin_until(lambda: bus.counts(ADDR, 4)[1] == FULL_DUTY)
    assert call(True).success
    assert bus.counts(ADDR, 4)[2]
    pub.publish(Twist(linear=Vector3(x=0.25)))
    spin_until(lambda: node.commands >= 2)
    assert node.commands == 2 and bus.counts(ADDR, 4)[2]  # received but not obeyed
    assert call(False).success
    pub.publish(Twist(linear=Vector3(x=0.25)))
    assert spin_until(lambda: not bus.counts(ADDR, 4)[2])


def test_i2c_exception_in_a_command_stops_the_car_and_node_lives_on(car, spin_until):
    node, bus, _, _, probe = car
    pub = _publish_twist(probe, spin_until, 0.25, 1.0)
    assert spin_until(lambda: bus.counts(ADDR, 4)[1] == FULL_DUTY)
    bus.errors.append(OSError(121, "Remote I/O error"))
    msg = Twist()
    msg.linear.x = 0.1
    pub.publish(msg)
    assert spin_until(lambda: node.drive_errors == 1)
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 5)[2]
    assert bus.counts(ADDR, 0)[1] == STRAIGHT_COUNTS
    msg.linear.x = math.nan
    pub.publish(msg)
    assert spin_until(lambda: node.bad_commands == 1)
    assert bus.counts(ADDR, 4)[2]


def test_spi_errors_are_reported_on_diagnostics_and_survived(car, spin_until):
    node, _, _, spi, probe = car
    fronts, diags = [], []
    probe.create_subscription(Range, "sonar/front", fronts.append, QOS)
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, QOS)
    assert spin_until(lambda: fronts)
    spi.errors.extend([OSError(5, "Input/output error")] * 18)  # 6 sensors x 3 attempts: a whole poll fails
    assert spin_until(lambda: not spi.errors, timeout=3.0)
    fronts.clear()
    assert spin_until(lambda: fronts, timeout=3.0)  # back after the backoff
    assert spin_until(lambda: diags and int(_value(diags[-1], "hardware: sonars", "spi_errors")) > 0, timeout=3.0)
    assert node.poller.failed_reads > 0


def test_missing_pca9685_keeps_the_node_up_and_a_late_drive_starts_latched(ros_context, executor, spin_until,
                                                                            monkeypatch):
    monkeypatch.setattr(hardware_node, "DRIVE_RETRY_PERIOD", 0.1)
    devices = fake_devices()
    bus = devices.i2c_factory(1)
    bus.errors.append(OSError(121, "Remote I/O error"))  # the chip does not answer at start
    node = HardwareNode(devices=devices, context=ros_context)
    probe = Node("probe", context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    assert node.driver is None
    assert node.diagnostics().status[1].level == DiagnosticStatus.ERROR
    client = probe.create_client(SetBool, "hardware/emergency_stop")
    assert spin_until(client.service_is_ready)
    future = client.call_async(SetBool.Request(data=True))
    assert spin_until(future.done) and future.result().success
    assert spin_until(lambda: node.driver is not None, timeout=3.0)  # retried and up
    assert node.driver.estopped
    assert node.driver.command(0.25, 0.0, now=0.0) is False
    assert bus.counts(ADDR, 4)[2]


def test_destroy_stops_motors_and_centres_steering(ros_context, spin_until):
    devices = fake_devices()
    node = HardwareNode(devices=devices, context=ros_context)
    bus = devices.i2c_factory(1)
    node.driver.command(0.25, 2.0, now=0.0)
    assert not bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 0)[1] != STRAIGHT_COUNTS
    node.destroy_node()
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 5)[2]
    assert bus.counts(ADDR, 0)[1] == STRAIGHT_COUNTS
    assert bus.closed


def test_sigterm_stops_the_car_and_exits_cleanly():
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(
        [sys.executable, "-c", "from qpicar_ros.nodes.hardware_node import main; main()",
         "--ros-args", "-p", "use_fake_devices:=true"],
        cwd=root, env=dict(os.environ, PYTHONUNBUFFERED="1"), stderr=subprocess.PIPE, stdout=subprocess.PIPE,
        text=True)
    try:
        _wait_for_line(proc, "hardware node up")
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "motors stopped, steering centred" in out + err


def _wait_for_line(proc, text):
    for line in proc.stderr:
        if text in line:
            return
    raise AssertionError(f"node exited before logging {text!r}")


def _value(array, status_name, key):
    status = next(s for s in array.status if s.name == status_name)
    return next(kv.value for kv in status.values if kv.key == key)
