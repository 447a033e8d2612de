"""Fault injection into running nodes on an in-process executor (issue 13, 17; msg_notes/faults.md)."""
import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Twist
from rclpy.node import Node

from qpicar_ros.hardware.config import fake_devices
from qpicar_ros.hardware_node import QOS, HardwareNode

ADDR = 0x40


def test_80_non_finite_commands_stop_the_car_and_turn_the_drive_diagnostic_warn(ros_context, executor, spin_until):
    devices = fake_devices()
    node = HardwareNode(devices=devices, context=ros_context)
    probe = Node("probe", context=ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    bus = devices.i2c_factory(1)
    pub = probe.create_publisher(Twist, "cmd_vel", QOS)
    assert spin_until(lambda: pub.get_subscription_count() > 0)
    drive = next(s for s in node.diagnostics().status if s.name == "hardware: drive")
    assert drive.level == DiagnosticStatus.OK
    good = Twist()
    good.linear.x = 0.25
    pub.publish(good)
    assert spin_until(lambda: node.commands == 1 and not bus.counts(ADDR, 4)[2])
    for i in range(80):
        bad = Twist()
        bad.linear.x, bad.angular.z = (math.nan, 0.0) if i % 2 else (0.25, math.inf)
        pub.publish(bad)
        assert spin_until(lambda n=i + 1: node.bad_commands == n)  # one at a time: the QoS keeps the last 10
    assert bus.counts(ADDR, 4)[2] and bus.counts(ADDR, 5)[2]  # motors held off
    drive = next(s for s in node.diagnostics().status if s.name == "hardware: drive")
    assert drive.level == DiagnosticStatus.WARN and "non-finite" in drive.message and "80" in drive.message
    assert {kv.key: kv.value for kv in drive.values}["bad_commands"] == "80"
