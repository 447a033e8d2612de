"""The stress set (sim_bridge/stress.py): each held-out case builds, changes what it says, a reactive run completes."""
import dataclasses
import math

import numpy as np
import pytest

from qpicar_ros.core import params
from sim_bridge import stress
from sim_bridge.fidelity import CAR, FidelityProfile
from sim_bridge.headless import GraphConfig, HeadlessRun
from sim_bridge.world import World, WorldConfig

NAMES = ("sonar_delay", "spurious_echoes", "servo_slew", "wheel_angle", "motor_lag", "room")
SPEED = WorldConfig().car.forward_speed
PERIOD = WorldConfig().control_period


def config(name: str, **extra) -> WorldConfig:
    """The World of a case as the sim node and the headless runner build it, with `extra` sim parameters on top."""
    return GraphConfig.of({"sim": {**stress.overrides(name)["sim"], **extra}}).sim.world


def test_the_set_names_its_cases_and_hands_out_fresh_overrides():
    assert stress.names() == NAMES
    for name in NAMES:
        case = stress.STRESS_CASES[name]
        assert case.doc and stress.overrides(name) == {"sim": case.sim} and case.sim["profile"] == "car"
        params.build(WorldConfig, case.sim)  # every value is a valid sim parameter
    stress.overrides("motor_lag")["sim"]["seed"] = 3
    stress.overrides("room")["sim"]["circle_obstacles"].clear()
    assert "seed" not in stress.overrides("motor_lag")["sim"] and stress.overrides("room")["sim"]["circle_obstacles"]
    with pytest.raises(ValueError, match="unknown stress case"):
        stress.overrides("fog")


@pytest.mark.parametrize("name, sensing, actuation", [
    ("sonar_delay", {"delay": 0.25}, {}),
    ("spurious_echoes", {"crosstalk_probability": 0.01}, {}),
    ("servo_slew", {}, {"servo_slew_rate": CAR.actuation.servo_slew_rate / 1.5}),
    ("wheel_angle", {}, {"max_wheel_angle": tuple(0.8 * a for a in CAR.actuation.max_wheel_angle)}),
    ("motor_lag", {}, {"motor_time_constant": 2 * CAR.actuation.motor_time_constant}),
    ("room", {}, {}),
])
def test_each_case_is_the_car_profile_with_only_its_own_change(name, sensing, actuation):
    expected = FidelityProfile(dataclasses.replace(CAR.sensing, **sensing),
                               dataclasses.replace(CAR.actuation, **actuation))
    assert _close(config(name).fidelity, expected)
    assert (config(name).segment_obstacles != ()) == (name == "room")


def _close(a: FidelityProfile, b: FidelityProfile) -> bool:
    """Equal up to float rounding (x 0.8 of a range, / 1.5)."""
    def flat(p):
        return [getattr(getattr(p, part), f.name) for part in ("sensing", "actuation")
                for f in dataclasses.fields(getattr(p, part))]
    return all(type(x) is type(y) and (x is None or np.allclose(x, y, rtol=1e-12, atol=0.0))
               for x, y in zip(flat(a), flat(b), strict=True))


def test_the_scaled_values_follow_the_car_profile():
    assert math.degrees(CAR.actuation.servo_slew_rate) == pytest.approx(300.0)  # 60 deg per 0.2 s
    assert config("servo_slew").fidelity.actuation.servo_slew_rate == pytest.approx(200.0 * math.pi / 180)
    assert [math.degrees(a) for a in config("wheel_angle").fidelity.actuation.max_wheel_angle] == pytest.approx(
        [17.6, 22.4])
    assert config("motor_lag").fidelity.actuation.motor_time_constant == pytest.approx(0.30)
    assert config("sonar_delay").fidelity.sensing.delay == 0.25 and CAR.sensing.delay == 0.0


def ages(cfg: WorldConfig, seed: int, steps: int = 400) -> np.ndarray:
    w = World(cfg, seed=seed)
    result, out = w.reset(), []
    for i in range(steps):
        result = w.reset() if result.contact else w.step(SPEED, 0.4 if i % 20 < 10 else -0.4)
        out += [result.time - t for t in result.capture_times.values()]
    return np.array(out)


def test_sonar_delay_makes_every_reading_a_quarter_second_older():
    car, delayed = ages(config("sonar_delay", sensing_delay=[]), 1), ages(config("sonar_delay"), 1)
    # A reading of the car is one finished slot to one cycle plus a slot old (0.055-0.585 s); delayed, 0.25 s more.
    assert car.min() >= 0.055 - 1e-9 and car.max() <= 9 * 0.065 + 1e-9
    assert delayed.min() >= 0.25 + 0.055 - 1e-9 and delayed.max() <= 0.25 + 9 * 0.065 + 1e-9
    assert delayed.mean() - car.mean() == pytest.approx(0.25, abs=0.02)


def test_a_delayed_reading_is_the_range_from_where_the_car_was_at_its_capture_time():
    # Noise-free, one ray, no lag or yaw noise: the car drives straight along +x; its front reading must be the
    # wall's distance from the pose at the reading's capture stamp (interpolated), >= 0.25 s before it arrives.
    cfg = config("sonar_delay", sonar_noise_std=0.0, sonar_rays=1, sensing_dropout=0.0,
                 sensing_crosstalk_probability=0.0, sensing_integer_cm=False, actuation_motor_time_constant=0.0,
                 actuation_yaw_rate_noise_std=0.0, actuation_battery=1.0, actuation_yaw_rate_scale=1.0)
    w = World(cfg, seed=2)
    first = w.set_pose(-0.45, 0.0, 0.0)
    times, xs, got = [first.time - 1.0, first.time], [-0.45, -0.45], []
    for _ in range(10):
        r = w.step(SPEED, 0.0)
        times.append(r.time)
        xs.append(r.pose[0])
        got.append((r.time, r.capture_times["front"], r.readings["front"]))
    hl, radius = cfg.car_length / 2, cfg.arena_radius
    for now, captured, reading in got:
        assert now - captured >= 0.25 + 0.055 - 1e-9
        assert reading == pytest.approx(radius - hl - float(np.interp(captured, times, xs)), abs=0.0051)
    assert got[-1][2] > radius - hl - xs[-1] + 0.05  # the car is nearer the wall than its reading says


def test_spurious_echoes_come_at_one_percent_of_the_pings():
    w = World(config("spurious_echoes", sensing_dropout=0.0), seed=4)
    last = w.set_pose(0.0, 0.0, 0.0).capture_times
    short = pings = 0
    for _ in range(3000):  # standing in the centre: every true range is >= 0.6 m, a reading <= 0.30 m is spurious
        r = w.step(0.0, 0.0)
        for name, t in r.capture_times.items():
            if t != last[name]:
                pings += 1
                short += r.readings[name] <= 0.30
        last = r.capture_times
    assert pings > 8000
    assert short / pings == pytest.approx(0.01, abs=0.003)


def test_servo_slew_takes_one_and_a_half_times_as_long_lock_to_lock():
    turns = {}
    for name, extra in (("car", {"actuation_servo_slew_rate": []}), ("servo_slew", {})):
        w = World(config("servo_slew", actuation_yaw_rate_noise_std=0.0, **extra), seed=0)
        w.set_pose(0.0, 0.0, 0.0)
        w.step(SPEED, 10.0)  # full left lock
        w.step(SPEED, 10.0)
        before = w._drivetrain.servo
        w.step(SPEED, -10.0)  # toward full right: the servo slews for the whole period
        turns[name] = before - w._drivetrain.servo
    assert turns["servo_slew"] == pytest.approx(turns["car"] / 1.5)
    assert turns["car"] == pytest.approx(CAR.actuation.servo_slew_rate * PERIOD)


def test_wheel_angle_draws_from_the_car_range_times_0_8():
    w = World(config("wheel_angle"), seed=0)
    drawn = []
    for _ in range(50):
        w.reset()
        drawn.append(w.fidelity.actuation.max_wheel_angle)
        assert w._drivetrain.linkage == pytest.approx(drawn[-1] / w.car.max_steering)
    low, high = (0.8 * a for a in CAR.actuation.max_wheel_angle)
    assert low <= min(drawn) < low + 0.01 and high - 0.01 < max(drawn) <= high


def test_motor_lag_doubles_the_time_constant():
    speeds = {}
    for name, extra in (("car", {"actuation_motor_time_constant": []}), ("motor_lag", {})):
        w = World(config("motor_lag", **extra), seed=0)
        w.set_pose(0.0, 0.0, 0.0)
        w.step(SPEED, 0.0)  # from rest: the speed after one period of the exponential approach
        train = w._drivetrain
        speeds[name] = train.speed / train.steady_speed(SPEED)
    assert speeds["car"] == pytest.approx(1.0 - math.exp(-PERIOD / 0.15))
    assert speeds["motor_lag"] == pytest.approx(1.0 - math.exp(-PERIOD / 0.30))


def test_the_rooms_sonars_see_its_walls_and_pillar():
    cfg = config("room")
    w = World(cfg, seed=0)
    assert not w.set_pose(0.35, 0.0, 0.0).contact
    d, hl = w.true_distances(), cfg.car_length / 2
    assert d["front"] == pytest.approx(stress.ROOM_HALF_WIDTH - 0.35 - hl, abs=1e-9)  # the straight wall
    (px, py, pr), mount = stress.ROOM_PILLARS[0], 0.35 - hl
    # The centre pillar: no nearer than its surface from the rear sonar, no further than the straight-back ray's hit.
    assert math.hypot(mount - px, py) - pr - 1e-9 <= d["rear"] <= mount - px - math.sqrt(pr * pr - py * py) + 1e-9
    empty = World(config("room", segment_obstacles=[], circle_obstacles=[]), seed=0)
    empty.set_pose(0.35, 0.0, 0.0)
    assert empty.true_distances()["front"] > d["front"] + 0.07 and empty.true_distances()["rear"] > 0.9


def test_the_room_resets_inside_itself_clear_of_every_obstacle():
    cfg = config("room")
    w = World(cfg, seed=0)
    probe = World(dataclasses.replace(cfg, reset_clearance=cfg.reset_clearance - 1e-3), seed=0)
    for _ in range(300):
        result = w.reset()
        x, y, yaw = result.pose
        assert not result.contact and max(abs(x), abs(y)) < stress.ROOM_HALF_WIDTH - cfg.reset_clearance
        probe._move_to(x, y, yaw)
        probe._place_body()
        assert not probe.space.shape_query(probe._reset_shape)  # the outline keeps reset_clearance from everything


@pytest.mark.parametrize("wheel_deg, slip", [(22.0, 0.85), (28.0, 1.0)])  # the car's widest and tightest circles
def test_the_car_can_drive_a_full_lock_circle_in_the_room(wheel_deg, slip):
    w = World(config("room", actuation_max_wheel_angle=math.radians(wheel_deg), actuation_yaw_rate_scale=slip,
                     actuation_yaw_rate_noise_std=0.0, actuation_battery=1.0), seed=0)
    w.set_pose(0.3, 0.0, math.pi / 2)  # heading +y on the right of the centre pillar: the circle goes round it
    turned = 0.0
    for _ in range(100):  # 25 s
        result = w.step(SPEED, 10.0)
        assert not result.contact
        turned += result.twist[1] * PERIOD
    assert turned > 4 * math.pi  # two laps and more


@pytest.mark.parametrize("name", NAMES)
def test_a_reactive_headless_run_completes_under_each_case(name, tmp_path):
    run = HeadlessRun({"sim": {**stress.overrides(name)["sim"], "seed": 1},
                       "recovery": {"seed": 1, "crash_log": str(tmp_path / "c.csv")},
                       "agent": {"policy": "reactive", "learn": False, "checkpoint": str(tmp_path / "a.npz")}})
    assert run.world.config == config(name, seed=1)
    run.run_until(60.0)
    assert run.sim_time == pytest.approx(60.0)
    assert run.crashes >= 0 and run.stale_ticks < 240
