"""The simulated world without ROS: sonar geometry, contact, kinematics, determinism."""
import math

import numpy as np
import pytest

from qpicar_ros.core.layout import SONAR_MAX_RANGE, SONAR_NAMES
from sim_bridge.sonar import measure
from sim_bridge.world import World, WorldConfig

R = WorldConfig().arena_radius
HL, HW = WorldConfig().car_length / 2, WorldConfig().car_width / 2


def exact_world(**overrides) -> World:
    """A world without noise and with a single ray per sonar: readings are the geometric distance, rounded."""
    return World(WorldConfig(**{"profile": "ideal", "sonar_noise_std": 0.0, "sonar_rays": 1, **overrides}), seed=0)


def along_ray_to_wall(px: float, py: float, angle: float) -> float:
    """Distance from (px, py) along direction `angle` to the arena's circle."""
    dx, dy = math.cos(angle), math.sin(angle)
    b = px * dx + py * dy
    return -b + math.sqrt(b * b - (px * px + py * py - R * R))


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -2.0, math.pi])
def test_centred_car_reads_wall_distance_in_each_direction(yaw):
    result = exact_world().set_pose(0.0, 0.0, yaw)
    assert result.readings["front"] == pytest.approx(R - HL, abs=0.006)
    assert result.readings["rear"] == pytest.approx(R - HL, abs=0.006)
    assert result.readings["left"] == pytest.approx(R - HW, abs=0.006)
    assert result.readings["right"] == pytest.approx(R - HW, abs=0.006)
    diag = along_ray_to_wall(HL, HW, math.pi / 4)  # symmetric: the same for both diagonals at the centre
    assert result.readings["left_diag"] == pytest.approx(diag, abs=0.006)
    assert result.readings["right_diag"] == pytest.approx(diag, abs=0.006)


def test_off_centre_pose_reads_the_geometric_distance_of_every_sensor():
    x, y, yaw = 0.3, -0.2, 0.7
    result = exact_world().set_pose(x, y, yaw)
    c, s = math.cos(yaw), math.sin(yaw)
    mounts = {"left_diag": (HL, HW, 45), "front": (HL, 0, 0), "right_diag": (HL, -HW, -45),
              "left": (0, HW, 90), "right": (0, -HW, -90), "rear": (-HL, 0, 180)}
    for name, (mx, my, deg) in mounts.items():
        px, py = x + c * mx - s * my, y + s * mx + c * my
        expected = along_ray_to_wall(px, py, yaw + math.radians(deg))
        assert result.readings[name] == pytest.approx(expected, abs=0.006), name


def test_cone_reports_the_nearest_echo():
    # Near the wall and parallel to it, the side sonar's centre ray is perpendicular: shortest. The front sonar,
    # looking along the wall, sees it only through the cone's edge rays: nearer than its centre ray says.
    pose = (0.0, R - 0.15, 0.0)
    narrow = exact_world().set_pose(*pose)
    cone = exact_world(sonar_rays=9).set_pose(*pose)
    assert cone.readings["front"] < narrow.readings["front"] - 0.05
    assert cone.readings["left"] == pytest.approx(narrow.readings["left"], abs=0.011)


def test_noise_is_within_its_spread_and_quantised_to_1_cm():
    world = World(WorldConfig(profile="ideal", sonar_noise_std=0.005, sonar_rays=1), seed=3)
    truth = world.true_distances()["front"]
    samples = np.array([world.set_pose(0.0, 0.0, 0.0).readings["front"] for _ in range(400)])
    assert np.allclose(samples * 100, np.round(samples * 100))
    assert abs(samples.mean() - truth) < 0.003
    assert 0.002 < samples.std() < 0.009
    assert np.all(np.abs(samples - truth) < 0.03)


def test_out_of_range_readings_follow_rep_117():
    rng = np.random.default_rng(0)
    readings = measure(np.array([0.005, 0.5, 3.0, math.inf]), rng, 0.0, 0.0, 0.02, SONAR_MAX_RANGE)
    assert readings[0] == -math.inf and readings[1] == pytest.approx(0.5) and readings[2] == readings[3] == math.inf
    dropped = np.array(measure(np.full(1000, 0.5), rng, 0.0, 0.3, 0.02, SONAR_MAX_RANGE))
    assert 0.22 < np.isnan(dropped).mean() < 0.38


def test_driving_straight_ends_in_contact_and_the_car_stays_out_of_the_wall():
    world = exact_world()
    world.set_pose(0.0, 0.0, 0.0)
    results = [world.step(0.25, 0.0) for _ in range(40)]
    contact_at = next(i for i, r in enumerate(results) if r.contact)
    # From the centre the front is R - HL = 0.6 m from the wall; contact within the skin (5 mm) of it.
    per_step = 0.25 * world.config.control_period
    assert (contact_at + 1) * per_step >= R - HL - world.config.contact_skin
    assert contact_at * per_step < R - HL
    assert not any(r.contact for r in results[:contact_at])
    corner = math.hypot(results[-1].pose[0] + HL, HW)  # the curved wall meets the front corners first
    assert R - 2 * world.config.contact_skin < corner <= R + 0.001  # touching, not through
    assert results[-1].twist == (0.0, 0.0)  # blocked
    assert results[-1].readings["front"] == -math.inf


def test_reverse_backs_away_from_the_wall():
    world = exact_world()
    world.set_pose(R - HL - 0.002, 0.0, 0.0)
    assert world.step(0.0, 0.0).contact
    result = world.step(-0.25, 0.0)
    assert result.pose[0] == pytest.approx(R - HL - 0.002 - 0.25 * world.config.control_period, abs=1e-9)
    assert not result.contact
    assert result.twist == (-0.25, 0.0)


@pytest.mark.parametrize("angular_z", [1.0, 50.0, -50.0])
def test_steering_is_limited_to_45_degrees(angular_z):
    world = exact_world()
    world.set_pose(0.0, 0.0, 0.0)
    result = world.step(0.25, angular_z)
    max_yaw_rate = 0.25 * math.tan(math.radians(45.0)) / world.car.wheelbase
    expected = max(-max_yaw_rate, min(max_yaw_rate, angular_z))
    assert result.twist[1] == pytest.approx(expected)
    assert result.pose[2] == pytest.approx(expected * world.config.control_period)


def test_full_left_lock_drives_the_rear_axle_on_a_circle_of_the_wheelbase_radius():
    world = exact_world()
    world.set_pose(0.0, 0.0, 0.0)
    ax = world.config.rear_axle_x
    radius = world.car.wheelbase / math.tan(math.radians(45.0))
    v, w = world.car.action_twist(0)  # the report's "turn left"
    for _ in range(30):
        x, y, yaw = world.step(v, w).pose
        rear = (x + ax * math.cos(yaw), y + ax * math.sin(yaw))
        assert math.dist(rear, (ax, radius)) == pytest.approx(radius, abs=1e-9)
    assert yaw == pytest.approx(math.remainder(30 * w * world.config.control_period, 2 * math.pi))


def test_same_seed_gives_identical_runs_and_another_seed_differs():
    def run(seed):
        world = World(WorldConfig(profile="ideal", sonar_dropout=0.05), seed=seed)
        out = [world.reset()]
        rng = np.random.default_rng(99)
        for _ in range(200):
            out.append(world.step(0.25, float(rng.uniform(-2, 2))))
        return [(r.time, tuple(r.readings.values()), r.contact, r.pose) for r in out]

    assert repr(run(7)) == repr(run(7))  # repr: NaN == NaN
    assert repr(run(7)) != repr(run(8))


def test_reset_gives_collision_free_poses_with_clearance():
    world = World(WorldConfig(profile="ideal", sonar_noise_std=0.0), seed=1)
    for _ in range(200):
        result = world.reset()
        assert not result.contact
        assert min(world.true_distances()[n] for n in SONAR_NAMES) >= world.config.reset_clearance - 1e-9
    assert result.readings.keys() == set(SONAR_NAMES)


def test_reset_avoids_obstacles_and_sonars_see_them():
    obstacles = ((0.0, 0.0, 0.1),)
    wall = ((-0.3, 0.4, 0.3, 0.4),)
    world = World(WorldConfig(profile="ideal", sonar_noise_std=0.0, sonar_rays=1, circle_obstacles=obstacles,
                              segment_obstacles=wall), seed=2)
    for _ in range(100):
        x, y, _ = world.reset().pose
        assert math.hypot(x, y) > 0.1 + world.config.reset_clearance
    assert world.set_pose(-0.4, 0.0, 0.0).readings["front"] == pytest.approx(0.4 - 0.1 - HL, abs=0.006)
    assert world.set_pose(0.0, 0.2, 0.0).readings["left"] == pytest.approx(0.2 - HW, abs=0.006)
    # Driving into the pillar ends in contact, not through it.
    world.set_pose(-0.4, 0.0, 0.0)
    results = [world.step(0.25, 0.0) for _ in range(20)]
    assert results[-1].contact and results[-1].pose[0] + HL < -0.1 + 0.001


def test_time_advances_one_control_period_per_step_and_reset_keeps_the_clock():
    world = World(WorldConfig(profile="ideal", control_period=0.05), seed=0)
    for _ in range(10):
        world.step(0.1, 0.0)
    assert world.time == pytest.approx(0.5)
    assert world.reset().time == pytest.approx(0.5)


def test_nan_command_stops_the_car():
    world = exact_world()
    before = world.set_pose(0.0, 0.0, 0.0).pose
    assert world.step(math.nan, 0.0).pose == before


def test_invalid_config_is_refused():
    with pytest.raises(ValueError, match="sonar_rays"):
        WorldConfig(sonar_rays=0)
    with pytest.raises(ValueError, match="arena fits the car"):
        WorldConfig(arena_diameter=0.3)
