"""The simulation's markers: the ROS-free builder, and sim/markers (and /tf where tf2_msgs exists) from the sim."""
import math

import pytest
from geometry_msgs.msg import Twist
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Range
from visualization_msgs.msg import Marker, MarkerArray

from qpicar_ros.core.layout import CMD_VEL_TOPIC, SONARS
from sim_bridge.markers import CONE_ARC_POINTS, LINE_LIST, cone_length, scene_markers, step_markers
from sim_bridge.sim_node import SENSOR_QOS, SimNode
from sim_bridge.sonar import mount_points
from sim_bridge.visualisation import MARKERS_TOPIC, TFMessage
from sim_bridge.world import StepResult, World, WorldConfig

OBSTACLES = WorldConfig(circle_obstacles=((0.3, 0.3, 0.05),), segment_obstacles=((-0.4, 0.0, -0.4, 0.3),))


def cone_lengths(points) -> list[float]:
    """Distances from a cone's mount (its first point) to its arc (all but the first and last points)."""
    (mx, my), arc = points[0], points[1:-1]
    return [math.hypot(x - mx, y - my) for x, y in arc]


def test_scene_is_the_arena_wall_and_the_obstacles():
    wall, pillar, walls = scene_markers(OBSTACLES)
    assert [math.hypot(x, y) for x, y in wall.points] == pytest.approx([0.725] * (128 + 1))
    assert wall.points[0] == wall.points[-1]  # closed
    assert [math.hypot(x - 0.3, y - 0.3) for x, y in pillar.points] == pytest.approx([0.05] * len(pillar.points))
    assert walls.kind == LINE_LIST and walls.points == ((-0.4, 0.0), (-0.4, 0.3))


def test_each_cone_is_drawn_from_its_mount_to_its_reading():
    world = World(OBSTACLES, seed=1)
    result = world.set_pose(0.1, -0.2, 0.7)
    car, *cones = step_markers(world.config, result)
    mounts = mount_points(world.config.car_length, world.config.car_width)
    x, y, yaw = result.pose
    for sonar, marker in zip(SONARS, cones, strict=True):
        mx, my = mounts[sonar.name]
        assert marker.points[0] == pytest.approx((x + math.cos(yaw) * mx - math.sin(yaw) * my,
                                                  y + math.sin(yaw) * mx + math.cos(yaw) * my))
        assert cone_lengths(marker.points) == pytest.approx([result.readings[sonar.name]] * CONE_ARC_POINTS)
        # Across the beam: the arc's ends are 2 x half angle apart as seen from the mount.
        (ox, oy), (ax, ay), (bx, by) = marker.points[0], marker.points[1], marker.points[-2]
        spread = math.atan2(by - oy, bx - ox) - math.atan2(ay - oy, ax - ox)
        assert math.remainder(spread, 2 * math.pi) == pytest.approx(2 * world.config.sonar_half_angle)
    # The car's outline holds the pose: its corners' mean is the car's centre.
    corners = car.points[:4]
    assert (sum(p[0] for p in corners) / 4, sum(p[1] for p in corners) / 4) == pytest.approx((x, y))


def test_special_readings_draw_to_the_range_limits_or_not_at_all():
    cfg = WorldConfig()
    readings = {s.name: v for s, v in zip(SONARS, (math.inf, -math.inf, math.nan, 0.5, 0.5, 0.5), strict=True)}
    result = StepResult(0.0, readings, False, (0.0, 0.0, 0.0), (0.0, 0.0))
    _, no_echo, too_near, dropped, *_ = step_markers(cfg, result)
    assert cone_lengths(no_echo.points) == pytest.approx([cfg.sonar_max_range] * CONE_ARC_POINTS)
    assert cone_lengths(too_near.points) == pytest.approx([cfg.sonar_min_range] * CONE_ARC_POINTS)
    assert dropped.delete and cone_length(math.nan, cfg) is None


class MarkerProbe(Node):
    def __init__(self, context):
        super().__init__("marker_probe", context=context)
        self.arrays, self.ranges = [], {}
        self.create_subscription(MarkerArray, MARKERS_TOPIC, self.arrays.append, 10)
        for s in SONARS:
            self.create_subscription(Range, s.topic, lambda m, n=s.name: self.ranges.setdefault(
                (m.header.stamp.sec, m.header.stamp.nanosec), {}).__setitem__(n, m.range), SENSOR_QOS)
        self.cmd_pub = self.create_publisher(Twist, CMD_VEL_TOPIC, SENSOR_QOS)


def lockstep_sim_and_probe(ros_context, executor, spin_until, **params):
    """A lockstep sim (waiting 30 s for each command) and a MarkerProbe, connected, on the test executor."""
    probe = MarkerProbe(ros_context)
    params = {"mode": "lockstep", "lockstep_timeout": 30.0, **params}
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    for n in (probe, sim):
        executor.add_node(n)
    assert spin_until(lambda: sim.visualisation.marker_pub.get_subscription_count() == 1
                      and probe.cmd_pub.get_subscription_count() == 1)
    return sim, probe


def test_sim_publishes_markers_whose_cones_match_the_ranges_of_the_tick(ros_context, executor, spin_until):
    # The probe groups the Ranges by stamp: on the ideal profile every reading of a tick carries the tick's stamp
    # (the car profile stamps each with its capture time, msg_notes/topics.md "Capture times").
    sim, probe = lockstep_sim_and_probe(ros_context, executor, spin_until, circle_obstacles=[0.3, 0.3, 0.05],
                                        markers_max_rate=0.0, profile="ideal")
    for _ in range(3):
        ticks = sim.ticks
        probe.cmd_pub.publish(Twist())
        assert spin_until(lambda t=ticks: sim.ticks == t + 1 and probe.arrays
                          and probe.arrays[-1].markers[0].header.stamp.sec * 10**9
                          + probe.arrays[-1].markers[0].header.stamp.nanosec == sim.tick_ns)
    array = probe.arrays[-1]
    stamp = (array.markers[0].header.stamp.sec, array.markers[0].header.stamp.nanosec)
    assert spin_until(lambda: len(probe.ranges.get(stamp, {})) == len(SONARS))
    assert {m.header.frame_id for m in array.markers} == {"odom"}
    assert {m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in array.markers} == {sim.tick_ns}
    by_ns = {}
    for m in array.markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert [len(by_ns.get(ns, ())) for ns in ("arena", "obstacles", "car", "sonar_cones")] == [0, 0, 1, len(SONARS)]
    # The fixed scene went out with the first array after the probe matched, not with every tick.
    first = {m.ns for m in probe.arrays[0].markers}
    assert {"arena", "obstacles", "car", "sonar_cones"} <= first
    for sonar, marker in zip(SONARS, sorted(by_ns["sonar_cones"], key=lambda m: m.id), strict=True):
        reading = probe.ranges[stamp][sonar.name]
        assert marker.type == Marker.LINE_STRIP and math.isfinite(reading)
        assert cone_lengths([(p.x, p.y) for p in marker.points]) == pytest.approx([reading] * CONE_ARC_POINTS, abs=1e-6)


def test_sonar_frames_sit_on_the_mounts_the_simulator_casts_from(ros_context):
    sim = SimNode(context=ros_context)
    try:
        transforms = sim.visualisation.sonar_transforms(sim.get_clock().now().to_msg())
        mounts = mount_points(sim.world.config.car_length, sim.world.config.car_width)
        for sonar, t in zip(SONARS, transforms, strict=True):
            assert (t.header.frame_id, t.child_frame_id) == ("base_link", sonar.frame_id)
            assert (t.transform.translation.x, t.transform.translation.y) == pytest.approx(mounts[sonar.name])
            q = t.transform.rotation
            assert 2 * math.atan2(q.z, q.w) == pytest.approx(sonar.angle)
        base = sim.visualisation.base_transform(sim.last_result, sim.get_clock().now().to_msg())
        x, y, yaw = sim.last_result.pose
        assert (base.header.frame_id, base.child_frame_id) == ("odom", "base_link")
        assert (base.transform.translation.x, base.transform.translation.y) == pytest.approx((x, y))
        assert 2 * math.atan2(base.transform.rotation.z, base.transform.rotation.w) == pytest.approx(yaw)
    finally:
        sim.destroy_node()


@pytest.mark.skipif(TFMessage is None, reason="tf2_msgs is not installed (the pip route)")
def test_tf_static_and_tf_reach_a_subscriber(ros_context, executor, spin_until):
    from rclpy.qos import DurabilityPolicy, QoSProfile

    node = Node("tf_probe", context=ros_context)
    static, dynamic = [], []
    node.create_subscription(TFMessage, "/tf_static", static.append,
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    node.create_subscription(TFMessage, "/tf", dynamic.append, 100)
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("real_time_factor", value=8.0)])
    for n in (node, sim):
        executor.add_node(n)
    assert spin_until(lambda: static and dynamic, timeout=10.0)
    assert {t.child_frame_id for t in static[0].transforms} == {s.frame_id for s in SONARS}
    assert dynamic[-1].transforms[0].child_frame_id == "base_link"


def test_markers_are_throttled_to_their_wall_rate_while_the_ticks_go_on(ros_context, executor, spin_until):
    sim, probe = lockstep_sim_and_probe(ros_context, executor, spin_until, markers_max_rate=0.01)  # 1 per 100 s
    for _ in range(5):
        ticks = sim.ticks
        probe.cmd_pub.publish(Twist())
        assert spin_until(lambda t=ticks: sim.ticks == t + 1 and len(probe.ranges) >= t)
    assert spin_until(lambda: len(probe.ranges) >= sim.ticks - 1)
    assert len(probe.arrays) == 1 and {m.ns for m in probe.arrays[0].markers} >= {"arena", "car"}
