"""The Gymnasium environment over the headless World: API conformance, crash, recovery and time limit."""
import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from qpicar_ros.core.discretise import Thresholds, is_crash, levels  # noqa: E402
from qpicar_ros.core.layout import ACTION_FORWARD  # noqa: E402
from qpicar_ros.core.recovery import RecoveryConfig  # noqa: E402
from qpicar_ros.learning.reward import reward  # noqa: E402
from sim_bridge.gym_env import ENV_ID, QPiCarEnv  # noqa: E402


@pytest.mark.parametrize("observation", ["levels", "ranges"])
def test_check_env_passes(observation):
    env = QPiCarEnv(observation=observation)
    check_env(env, skip_render_check=True)
    assert env.action_space == gym.spaces.Discrete(3)


def drive_forward_until_crash(env, max_steps=200):
    for steps in range(1, max_steps + 1):
        obs, r, terminated, truncated, info = env.step(ACTION_FORWARD)
        if terminated or truncated:
            return steps, obs, r, terminated, truncated, info
    raise AssertionError(f"no crash driving straight for {max_steps} steps in a 1.45 m arena")


def test_straight_drive_crashes_into_the_wall_and_is_terminated():
    env = QPiCarEnv(time_limit=600.0, parameters={"agent": {"reward": "original"}})  # reward() below is the original
    obs, info = env.reset(seed=3)
    assert not is_crash(info["ranges"], Thresholds())
    steps, obs, r, terminated, truncated, info = drive_forward_until_crash(env)
    assert terminated and not truncated
    assert is_crash(info["ranges"], Thresholds())  # the report's rule, on the ranges the car sensed
    state = levels(info["ranges"], Thresholds())
    np.testing.assert_array_equal(obs, np.asarray(state, dtype=np.float32))
    assert r == reward(state)
    assert info["crash_free_duration"] == pytest.approx(steps * env.world.config.control_period)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(ACTION_FORWARD)


def test_reset_after_a_crash_runs_the_recovery_where_the_car_stands():
    config = RecoveryConfig()
    # The ideal world: the random-pose reset below must find a complete sonar set on its first tick (no dropouts).
    env = QPiCarEnv(recovery_config=config, parameters={"sim": {"profile": "ideal"}})
    env.reset(seed=3)
    *_, info = drive_forward_until_crash(env)
    crash_time, crash_pose = info["time"], info["pose"]
    obs, info = env.reset()
    assert not is_crash(info["ranges"], Thresholds())
    # Pause, three reverse steps, pause: the clock ran through the whole recovery ...
    least = config.pause_before + config.pause_after + config.reverse_steps * config.step_duration
    assert info["time"] - crash_time >= least - 1e-6
    # ... and the car only backed off from the wall: no jump to a new random pose. (Its centre, ahead of the
    # rear axle, moves up to sqrt(1 + (offset tan(max steering) / wheelbase)^2) times the axle's path.)
    car, offset = config.car, -env.world.config.rear_axle_x
    stretch = math.hypot(1.0, offset * math.tan(car.max_steering) / car.wheelbase)
    moved = math.dist(info["pose"][:2], crash_pose[:2])
    assert 0.0 < moved <= stretch * config.reverse_steps * config.step_duration * car.reverse_speed + 0.01
    assert math.hypot(*info["pose"][:2]) < math.hypot(*crash_pose[:2])  # away from the wall, toward the centre
    # A random pose on request instead: no recovery runs, the clock stands.
    *_, info = drive_forward_until_crash(env)
    crash_time = info["time"]
    _, info = env.reset(options={"random_pose": True})
    assert info["time"] == crash_time and not is_crash(info["ranges"], Thresholds())


def test_episodes_are_truncated_at_the_time_limit():
    period = QPiCarEnv().world.config.control_period
    env = QPiCarEnv(time_limit=10 * period)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    lengths = {True: [], False: []}
    steps = 0
    while len(lengths[False]) < 3:
        steps += 1
        _, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
        assert not (terminated and truncated)
        if terminated or truncated:
            lengths[terminated].append(steps)
            env.reset()
            steps = 0
    assert set(lengths[False]) == {10}  # ten control periods
    assert all(n <= 10 for n in lengths[True])


def test_ranges_observation_is_scaled_and_bad_arguments_are_refused():
    env = QPiCarEnv(observation="ranges")
    obs, info = env.reset(seed=1)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert obs[1] == pytest.approx(info["ranges"]["front"] / 2.55)  # front, scaled by the sonar's max range
    with pytest.raises(ValueError, match="action"):
        env.step(3)
    with pytest.raises(ValueError, match="observation"):
        QPiCarEnv(observation="pixels")
    with pytest.raises(ValueError, match="one crash rule"):
        QPiCarEnv(thresholds=Thresholds(crash=0.10), recovery_config=RecoveryConfig())


def test_registered_with_gymnasium():
    env = gym.make(ENV_ID, observation="levels", time_limit=5.0)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()


def test_sb3_peer_row_logs_every_crash(tmp_path):
    pytest.importorskip("stable_baselines3")
    from qpicar_ros.core.crash_stats import load_log, summarize
    from sim_bridge.sb3_peer import evaluate, train_sb3_dqn

    log = tmp_path / "sb3_dqn.csv"
    result = train_sb3_dqn(60.0, seed=0, crash_log=log, learning_starts=50)
    summary = summarize(result.session)
    assert summary.crashes > 0 and summary.training_time == pytest.approx(60.0, abs=0.3)
    logged = summarize(load_log(log))  # the log `qpicar report` reads holds the same episodes
    assert logged.crashes == summary.crashes
    assert logged.mean_duration == pytest.approx(summary.mean_duration, abs=1e-3)
    runs = evaluate(result.model, runs=2, seconds=20.0)
    assert [run.training_time for run in runs] == [pytest.approx(20.0)] * 2
