"""Car-faithful sensing and actuation (sim_bridge/fidelity.py): each effect against a hand-computed expectation."""
import json
import math

import numpy as np
import pytest
from world_reference import CASES, REFERENCE, trajectory

from sim_bridge.fidelity import (
    CAR,
    PROFILES,
    ActuationFidelity,
    Board,
    Drivetrain,
    FidelityProfile,
    SensingFidelity,
    fidelity_profile,
    measure_ping,
)
from sim_bridge.world import World, WorldConfig


def test_ideal_profile_reproduces_the_pre_fidelity_world_bit_for_bit():
    reference = json.loads(REFERENCE.read_text())
    for name, overrides in CASES.items():
        config = WorldConfig(fidelity=PROFILES["ideal"], **overrides)
        assert json.loads(json.dumps(trajectory(config, seed=3))) == reference[name], name


def test_car_is_the_world_default_and_ideal_a_named_profile():
    assert WorldConfig().fidelity == CAR and WorldConfig().profile == "car"
    assert WorldConfig(profile="ideal").fidelity.is_ideal
    assert fidelity_profile("ideal") == FidelityProfile()
    assert not CAR.is_ideal
    with pytest.raises(ValueError, match="unknown fidelity profile"):
        fidelity_profile("toy")


R = WorldConfig().arena_radius
HL = WorldConfig().car_length / 2
SPEED = WorldConfig().car.forward_speed


def world(sensing=None, actuation=None, seed=0, **overrides) -> World:
    """A noise-free single-ray world with only the given fidelity effects."""
    profile = FidelityProfile(sensing or SensingFidelity(), actuation or ActuationFidelity())
    return World(WorldConfig(**{"sonar_noise_std": 0.0, "sonar_rays": 1, "fidelity": profile, **overrides}), seed=seed)


def tilted_segment(x: float, incidence: float, half_length: float = 0.1) -> tuple[float, float, float, float]:
    """A wall segment crossing the x axis at x whose normal makes `incidence` with the x axis."""
    ex, ey = -math.sin(incidence), math.cos(incidence)  # perpendicular to the normal (cos i, sin i)
    return (x - half_length * ex, -half_length * ey, x + half_length * ex, half_length * ey)


@pytest.mark.parametrize("grazing_deg, expected", [(70.0, R - HL), (85.0, 0.40 - HL)])
def test_a_ray_at_80_degrees_incidence_gets_no_echo_beyond_the_grazing_angle(grazing_deg, expected):
    # The front ray runs along +x from (HL, 0); the segment at x = 0.40 is hit at 80 deg from its normal. Beyond a
    # 70 deg grazing angle it sends nothing back and the ray sees the arena wall at R - HL; within 85 deg it echoes.
    w = world(SensingFidelity(grazing_angle=math.radians(grazing_deg)),
              segment_obstacles=(tilted_segment(0.40, math.radians(80.0)),), reset_clearance=0.0)
    assert w.set_pose(0.0, 0.0, 0.0).readings["front"] == pytest.approx(expected, abs=0.0051)


def test_the_arena_wall_itself_goes_silent_at_grazing_incidence():
    # From (0, y0) along +x the circle is hit at sin(incidence) = y0 / R: 0.58 m off centre (0.8 R) that is
    # 53.13 deg. The left sonar (at x = -HL) hits nearly head-on and echoes.
    y0 = 0.8 * R
    incidence = math.degrees(math.acos(math.sqrt(R * R - y0 * y0) / R))
    assert incidence == pytest.approx(53.13, abs=0.01)
    silent = world(SensingFidelity(grazing_angle=math.radians(50.0))).set_pose(-HL, y0, 0.0)
    echoing = world(SensingFidelity(grazing_angle=math.radians(60.0))).set_pose(-HL, y0, 0.0)
    assert silent.readings["front"] == math.inf
    assert echoing.readings["front"] == pytest.approx(math.sqrt(R * R - y0 * y0), abs=0.0051)
    assert silent.readings["left"] == pytest.approx(math.sqrt(R * R - HL * HL) - y0 - WorldConfig().car_width / 2,
                                                    abs=0.0051)


def test_measure_ping_truncates_to_whole_centimetres_and_maps_the_board_limits():
    board = SensingFidelity(integer_cm=True)
    def ping(d):
        return measure_ping(d, 0.0, 1.0, 0.0, 1.0, board, 0.0, 0.0, 0.02, 2.55)
    assert ping(0.4699) == 0.46  # count / 58 truncates
    assert ping(2.549) == 2.54
    assert ping(2.55) == math.inf  # the firmware's max_distance 255: no echo
    assert ping(0.019) == -math.inf
    assert ping(math.inf) == math.inf
    assert measure_ping(0.4699, 0.0, 1.0, 0.0, 1.0, SensingFidelity(), 0.0, 0.0, 0.02, 2.55) == 0.47  # rounding


def test_crosstalk_and_dropout_replace_the_reading():
    s = SensingFidelity(crosstalk_probability=0.1, crosstalk_max_range=0.30, integer_cm=True)
    # A cross-talk draw below the probability: min + u (max - min) = 0.02 + 0.5 * 0.28 = 0.16 m, whatever is there.
    assert measure_ping(1.0, 0.0, 0.05, 0.5, 1.0, s, 0.0, 0.0, 0.02, 2.55) == 0.16
    assert measure_ping(1.0, 0.0, 0.15, 0.5, 1.0, s, 0.0, 0.0, 0.02, 2.55) == 1.0
    assert math.isnan(measure_ping(1.0, 0.0, 0.05, 0.5, 0.01, s, 0.02, 0.0, 0.02, 2.55))  # drop 0.01 < 0.02


def test_dropout_and_crosstalk_rates_in_the_world_match_their_probabilities():
    w = world(SensingFidelity(dropout=0.2, crosstalk_probability=0.1, crosstalk_max_range=0.3))
    readings = [w.set_pose(0.0, 0.0, 0.0).readings for _ in range(2000)]
    values = np.array([r[name] for r in readings for name in r])  # 12000 pings; the true ranges are >= 0.6 m
    dropped = np.isnan(values).mean()
    short = (values <= 0.30).mean()
    assert dropped == pytest.approx(0.2, abs=0.015)
    assert short == pytest.approx(0.8 * 0.1, abs=0.012)  # cross-talk on the pings that were not dropped


def test_each_reading_is_captured_in_its_channels_slot_from_the_pose_at_that_time():
    # 60 ms slots, 8 channels: a channel's reading is its latest finished slot, phase + k * 0.06 with k = channel
    # (mod 8), and the car driving straight at SPEED read the wall from where it was then.
    w = world(SensingFidelity(ping_period=0.06, board_channels=8), seed=5)
    phase = w._board.phase
    assert 0.0 <= phase < 0.48
    w.set_pose(-0.3, 0.0, 0.0)
    for _ in range(3):
        result = w.step(SPEED, 0.0)
    from qpicar_ros.core.layout import SONAR_BY_NAME
    for name, t in result.capture_times.items():
        k = round((t - phase) / 0.06)
        assert t == pytest.approx(phase + k * 0.06, abs=1e-9)
        assert k % 8 == SONAR_BY_NAME[name].channel
        assert result.time - 0.06 - 0.48 < t <= result.time - 0.06 + 1e-9  # the latest finished slot
    t_front = result.capture_times["front"]
    x_then = -0.3 + SPEED * max(t_front - 0.0, 0.0)  # set_pose at time 0, straight at SPEED since
    assert result.readings["front"] == pytest.approx(R - HL - x_then, abs=0.0051)
    assert result.pose[0] == pytest.approx(-0.3 + SPEED * 0.75)


def test_a_held_reading_repeats_until_its_channel_is_pinged_again():
    w = world(SensingFidelity(ping_period=0.06, board_channels=8, dropout=0.5), seed=1)
    w.set_pose(0.0, 0.0, 0.0)
    seen = [w.step(0.0, 0.0) for _ in range(40)]  # 0.25 s steps, a 0.48 s cycle: a channel is new every 2nd step
    for a, b in zip(seen, seen[1:], strict=False):
        for name in a.readings:
            if a.capture_times[name] == b.capture_times[name]:
                assert repr(a.readings[name]) == repr(b.readings[name])
    assert {b.capture_times["front"] - a.capture_times["front"] for a, b in zip(seen, seen[1:], strict=False)} \
        >= {0.0}


def test_servo_slew_limits_the_steering_change_per_period():
    train = Drivetrain(ActuationFidelity(servo_slew_rate=1.0), math.radians(45), SPEED, 0.14)
    v, w = train.substep(math.radians(45), SPEED, 0.25, 0.0)
    assert train.servo == pytest.approx(0.25)  # 1 rad/s for 0.25 s
    assert w == pytest.approx(SPEED * math.tan(0.125) / 0.14)  # the ramp's mean angle over the period
    train.servo = 0.0
    train.substep(0.1, SPEED, 0.25, 0.0)  # 0.1 s ramp to 0.1 rad, then 0.15 s holding it
    _, w = Drivetrain(ActuationFidelity(servo_slew_rate=1.0), math.radians(45), SPEED, 0.14).substep(
        0.1, SPEED, 0.25, 0.0)
    assert w == pytest.approx(SPEED * math.tan((0.05 * 0.1 + 0.1 * 0.15) / 0.25) / 0.14)
    train.substep(math.radians(45), SPEED, 1.0, 0.0)
    assert train.servo == pytest.approx(math.radians(45))  # reached, not overshot


def test_linkage_turns_the_wheels_to_max_wheel_angle_at_full_servo_lock():
    w = world(actuation=ActuationFidelity(max_wheel_angle=math.radians(30.0)))
    w.set_pose(0.0, 0.0, 0.0)
    result = w.step(*w.car.action_twist(0))  # full left: servo 45 deg, wheels 30 deg
    assert result.pose[2] == pytest.approx(SPEED * math.tan(math.radians(30.0)) / 0.14 * 0.25)


def test_first_order_motor_lag_reaches_63_percent_after_one_time_constant():
    train = Drivetrain(ActuationFidelity(motor_time_constant=0.1), math.radians(45), SPEED, 0.14)
    v_mean, _ = train.substep(0.0, SPEED, 0.1, 0.0)
    assert train.speed == pytest.approx(SPEED * (1 - math.exp(-1)))  # 63.2 %
    assert train.speed / SPEED == pytest.approx(0.632, abs=0.001)
    # The distance of the exponential approach: SPEED * (dt - tau (1 - e^-1)).
    assert v_mean * 0.1 == pytest.approx(SPEED * (0.1 - 0.1 * (1 - math.exp(-1))))
    w = world(actuation=ActuationFidelity(motor_time_constant=0.1), control_period=0.1)
    w.set_pose(0.0, 0.0, 0.0)
    assert w.step(SPEED, 0.0).pose[0] == pytest.approx(SPEED * (0.1 - 0.1 * (1 - math.exp(-1))))


def test_speed_follows_the_pwm_duty_through_dead_band_and_battery():
    train = Drivetrain(ActuationFidelity(deadband_duty=0.2, battery=0.9), math.radians(45), SPEED, 0.14)
    assert train.steady_speed(SPEED) == pytest.approx(0.9 * SPEED)  # 65 % duty at 90 % battery
    assert train.steady_speed(-SPEED) == pytest.approx(-0.9 * SPEED)
    assert train.steady_speed(0.2) == pytest.approx(0.9 * SPEED * (0.52 - 0.2) / (0.65 - 0.2))  # duty 52 %
    assert train.steady_speed(0.05) == 0.0  # duty 13 % is inside the dead band


def test_yaw_rate_scale_and_noise():
    w = world(actuation=ActuationFidelity(yaw_rate_scale=0.5))
    w.set_pose(0.0, 0.0, 0.0)
    assert w.step(*w.car.action_twist(0)).pose[2] == pytest.approx(0.5 * SPEED * math.tan(math.radians(45)) / 0.14
                                                                   * 0.25)
    noisy = world(actuation=ActuationFidelity(yaw_rate_noise_std=0.4), seed=2)
    turns = []
    for _ in range(2000):
        noisy.set_pose(0.0, 0.0, 0.0)
        turns.append(noisy.step(SPEED, 0.0).pose[2] / 0.25)  # straight: the yaw rate is the noise alone
    assert np.std(turns) == pytest.approx(0.4, rel=0.05)
    assert abs(np.mean(turns)) < 0.03


def car_run(seed: int, steps: int = 400) -> list[str]:
    w = World(WorldConfig(fidelity=CAR), seed=seed)
    rng = np.random.default_rng(seed)
    out, result = [], w.reset()
    for _ in range(steps):
        out.append(repr((result.readings, result.capture_times, result.pose, w.fidelity)))
        result = w.reset() if result.contact else w.step(*w.car.action_twist(int(rng.integers(0, 3))))
    return out


def test_a_seed_reproduces_a_randomised_car_run_exactly():
    assert car_run(4) == car_run(4)
    assert car_run(4) != car_run(5)


def test_ranges_are_sampled_once_per_episode_within_their_bounds():
    w = World(WorldConfig(fidelity=CAR), seed=0)
    episodes = []
    for _ in range(20):
        first = w.fidelity
        w.step(SPEED, 0.0)
        assert w.fidelity is first  # constant within an episode
        episodes.append(first)
        w.reset()
    batteries = {e.actuation.battery for e in episodes}
    assert len(batteries) == 20
    assert all(0.85 <= b <= 1.05 for b in batteries)
    assert all(0.055 <= e.sensing.ping_period <= 0.065 for e in episodes)
    assert not any(isinstance(getattr(e.sensing, f), tuple) for e in episodes for f in ("ping_period", "grazing_angle"))


def test_a_new_episode_after_a_recovery_draws_the_ranges_anew_and_the_car_carries_on():
    w = World(WorldConfig(fidelity=CAR), seed=0)
    first = w.fidelity
    commands = (SPEED, SPEED, 0.0, -SPEED, -SPEED, 0.0)  # driving, the crash's stop, the reverse, a pause
    for speed in commands:
        before = w.step(speed, 0.0)
        assert w.fidelity is first  # no new draw until the car drives forward again
    train, board = w._drivetrain, w._board
    servo, motor, slots = train.servo, train.speed, board.slots(w.time)
    w._next_episode()  # what the next forward command does first (step below), seen in isolation
    assert w.fidelity != first and w.fidelity.actuation.battery != first.actuation.battery
    assert train.a is w.fidelity.actuation and board.s is w.fidelity.sensing  # the new draws drive the car
    assert (train.servo, train.speed) == (servo, motor)  # the servo and the motor carry on
    assert board.slots(w.time) == slots  # the same slot at the same instant, at the new ping period
    w = World(WorldConfig(fidelity=CAR), seed=0)  # the same run through step() alone
    for speed in commands:
        before = w.step(speed, 0.0)
    after = w.step(SPEED, 0.0)
    assert w.fidelity != first  # drawn on the first forward command after the reverse
    held = [n for n, t in after.capture_times.items() if t == before.capture_times[n]]
    assert 0 < len(held) < 6  # a 0.25 s step is about half a board cycle: some channels were pinged, some not
    for name in held:  # a held reading keeps its value (and, above, its capture time) across the new draw
        assert repr(after.readings[name]) == repr(before.readings[name])
    for name in set(after.readings) - set(held):
        assert before.capture_times[name] < after.capture_times[name] < after.time  # pinged since
    second = w.fidelity
    w.step(SPEED, 0.0)
    assert w.fidelity is second  # one draw per episode


def test_invalid_profiles_are_refused():
    with pytest.raises(ValueError, match="ping_period"):
        FidelityProfile(SensingFidelity(ping_period=-0.1))
    with pytest.raises(ValueError, match="battery range"):
        FidelityProfile(actuation=ActuationFidelity(battery=(1.1, 0.9)))
    Board(SensingFidelity(), (0, 1), 0.0)  # a board of an ideal sensing is harmless


def test_a_car_flush_against_the_wall_slides_along_it_instead_of_sticking():
    # Right side on the wall, heading along it: the ideal World refuses every move that would press a corner into
    # the concave wall, so straight ahead it stops within a centimetre; the car profile's drivetrain slides on.
    hw = WorldConfig().car_width / 2
    x0 = math.sqrt((R - 0.002) ** 2 - HL ** 2) - hw  # the front-right corner 2 mm inside the skin
    ideal = World(WorldConfig(profile="ideal", sonar_rays=1), seed=0)
    ideal.set_pose(x0, 0.0, math.pi / 2)
    sliding = world(actuation=ActuationFidelity(substeps=2))
    sliding.set_pose(x0, 0.0, math.pi / 2)
    for _ in range(4):
        stuck, slid = ideal.step(SPEED, 0.0), sliding.step(SPEED, 0.0)
    assert stuck.pose[1] < 0.02 and stuck.twist == (0.0, 0.0)
    assert slid.pose[1] > 0.05  # of 0.25 m commanded: pushed out and slowed by the wall, but not stuck
    assert math.hypot(*slid.pose[:2]) < R  # still inside the arena


def test_plain_python_wall_echo_equals_the_vectorised_cast():
    # The car profile casts the few sonars pinged in a step in plain Python (wall only) and every sonar with numpy
    # (with obstacles): both must see the same echoes.
    w = World(WorldConfig(fidelity=CAR), seed=0)
    rng = np.random.default_rng(1)
    for _ in range(200):
        r, phi = 0.55 * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
        x, y = r * math.cos(phi), r * math.sin(phi)
        yaws = rng.uniform(-math.pi, math.pi, size=6)
        min_cos = math.cos(rng.uniform(0.3, 1.5))
        xs, ys = np.full(6, x) + rng.normal(0, 0.01, 6), np.full(6, y) + rng.normal(0, 0.01, 6)
        vectorised = w.sonars.echo_distances(xs, ys, yaws, R, (), (), min_cos)
        plain = [w.sonars.wall_echo(i, xs[i], ys[i], yaws[i], R, min_cos) for i in range(6)]
        assert plain == pytest.approx(vectorised.tolist(), abs=1e-12)


def test_profile_and_fidelity_parameters_reach_the_world_on_every_path(tmp_path):
    from qpicar_ros.core import params
    from sim_bridge.gym_env import QPiCarEnv
    from sim_bridge.headless import GraphConfig, HeadlessRun

    settings = {"profile": "ideal", "sensing_crosstalk_probability": 0.01, "actuation_battery": [0.9, 1.0],
                "sensing_integer_cm": True, "actuation_substeps": 2}
    expected = FidelityProfile(SensingFidelity(crosstalk_probability=0.01, integer_cm=True),
                               ActuationFidelity(battery=(0.9, 1.0), substeps=2))
    assert params.build(WorldConfig, settings).fidelity == expected
    assert GraphConfig.of({"sim": settings}).sim.world.fidelity == expected
    overrides = {"sim": settings, "recovery": {"crash_log": str(tmp_path / "log.csv")},
                 "agent": {"checkpoint": str(tmp_path / "q.npz")}}
    assert HeadlessRun(overrides).world.config.fidelity == expected
    assert QPiCarEnv(parameters={"sim": settings}).world.config.fidelity == expected
    assert GraphConfig.of({}).sim.world.fidelity == CAR  # the default profile, config/sim.yaml's [] everywhere
    assert params.build(WorldConfig, {"profile": "ideal"}).fidelity.is_ideal
    for bad in ({"sensing_ping_period": [0.1]}, {"sensing_integer_cm": 1}, {"profile": "toy"},
                {"actuation_battery": [1.1, 0.9]}, {"sensing_ping_period": -1.0}):
        with pytest.raises(ValueError):
            params.build(WorldConfig, bad)
