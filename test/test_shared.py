"""The shared pieces every node relies on: message records, parameters, car model, atomic files, domains."""
import math

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from qpicar_ros.core.atomic_io import atomic_write_bytes
from qpicar_ros.core.car_model import CarModel
from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT
from qpicar_ros.ros import ros_env
from qpicar_ros.ros.messages import (
    CrashEvent,
    Progress,
    StateRecord,
    decode_record,
    decode_state,
    encode_record,
    encode_state,
)
from qpicar_ros.ros.ros_wiring import declare


def test_state_record_round_trip_and_foreign_layout_refused():
    record = StateRecord((2, 1, 0, -1, 2), True, 12, 500_000_000)
    assert decode_state(encode_state(record)) == record
    assert record.stamp == pytest.approx(12.5)
    msg = encode_state(record)
    msg.data = [*msg.data[:-1]]  # one field short
    with pytest.raises(ValueError, match="expected fields"):
        decode_state(msg)
    msg = encode_state(record)
    msg.data[0] = 7
    with pytest.raises(ValueError, match="-1..2"):
        decode_state(msg)


def test_a_state_with_its_sets_readings_round_trips_them_exactly():
    import numpy as np

    from qpicar_ros.core.layout import STATE_SENSORS
    from qpicar_ros.ros.messages import SonarSetStamps, decode_state_readings

    record = StateRecord((2, 1, 0, -1, 2), False, 12, 500_000_000)
    values = [0.3, math.inf, -math.inf, 1.234567, 2.5]
    readings = {n: float(np.float32(v)) for n, v in zip(STATE_SENSORS, values, strict=True)}
    captures = {"left_diag": 12_440_000_000, "front": None, "right_diag": 12_499_999_999, "left": 0, "right": 7}
    sonar_set = SonarSetStamps(record.stamp_ns, captures, {**readings, "rear": 0.5}, (0.02, 2.55))
    msg = encode_state(record, sonar_set)
    assert decode_state(msg) == record  # either layout gives the record
    got_record, got = decode_state_readings(msg)
    assert got_record == record and got.tick_ns == record.stamp_ns and got.captures == captures
    # float32-exact, REP 117's infinities too; no reading in the set (front): NaN, as sonar/set has it
    echoed = {n: v for n, v in readings.items() if n != "front"}
    assert {n: v for n, v in got.readings.items() if n != "front"} == echoed
    assert math.isnan(got.readings["front"]) and got.range_limits == (float(np.float32(0.02)), float(np.float32(2.55)))
    assert decode_state_readings(encode_state(record)) == (record, None)  # the plain layout: no readings
    msg.data[11] = 1_000_000_000  # left_diag's capture nanosec, out of range
    with pytest.raises(ValueError, match="not a capture stamp"):
        decode_state_readings(msg)


def test_float_records_round_trip_and_refuse_each_other():
    event = CrashEvent(3, 12.5, 4.25)
    assert decode_record(CrashEvent, encode_record(event)) == event
    assert isinstance(decode_record(CrashEvent, encode_record(event)).episode, int)
    with pytest.raises(ValueError, match="episode,epsilon"):
        decode_record(Progress, encode_record(event))


def test_car_model_twist_and_steering_are_inverse():
    car = CarModel()
    for action, sign in ((ACTION_LEFT, 1), (ACTION_FORWARD, 0), (ACTION_RIGHT, -1)):
        v, w = car.action_twist(action)
        assert v == car.forward_speed
        assert math.copysign(1, w) * (w != 0) == sign
        assert car.steering_from_twist(v, w) == pytest.approx(sign * car.max_steering)
    # Reverse with the wheels turned left yaws the car clockwise (REP 103).
    v, w = car.twist_for(-car.reverse_speed, car.max_steering)
    assert w < 0 and car.steering_from_twist(v, w) == pytest.approx(car.max_steering)
    # A yaw rate beyond the servo's reach is clipped to the limit.
    assert car.steering_from_twist(0.1, 100.0) == pytest.approx(car.max_steering)


def test_declare_sets_ranges_and_choices(ros_context):
    node = Node("params_test", context=ros_context)
    try:
        assert declare(node, "speed", 0.25, "m/s", low=0.0, high=1.0) == 0.25
        assert declare(node, "algorithm", "dqn", "learner", choices=("qlearning", "dqn")) == "dqn"
        assert not node.set_parameters([Parameter("speed", value=5.0)])[0].successful
        assert not node.set_parameters([Parameter("algorithm", value="sarsa")])[0].successful
        assert node.set_parameters([Parameter("algorithm", value="qlearning")])[0].successful
    finally:
        node.destroy_node()


def test_atomic_write_replaces_whole_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "sub" / "table.npz"
    atomic_write_bytes(target, b"old")
    atomic_write_bytes(target, b"new contents")
    assert target.read_bytes() == b"new contents"
    assert [p.name for p in target.parent.iterdir()] == ["table.npz"]


def test_claimed_domains_are_distinct_and_env_is_localhost():
    env = ros_env.isolated_env({"ROS_LOCALHOST_ONLY": "1"})
    other = ros_env.isolated_env({})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "ROS_LOCALHOST_ONLY" not in env
    assert env["ROS_DOMAIN_ID"] != other["ROS_DOMAIN_ID"]
