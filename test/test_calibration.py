"""The calibration tool (sim_bridge/calibration.py): the original DQN's behaviour, the table's statistics."""
import math

import numpy as np
import pytest

from sim_bridge.calibration import (
    block_means,
    drive,
    floor_mean,
    full_left_policy,
    main,
    original_dqn_policy,
    with_settings,
)
from sim_bridge.fidelity import CAR
from sim_bridge.world import WorldConfig


@pytest.mark.parametrize("episodes, epsilon", [(0, 0.7), (60, 0.4), (139, 0.005), (500, 0.005)])
def test_original_dqn_is_full_left_except_for_epsilon_random_actions(episodes, epsilon):
    act, rng = original_dqn_policy(), np.random.default_rng(0)
    actions = np.array([act(episodes, rng) for _ in range(30000)])
    # A random action is uniform over three, so it differs from full left (0) with probability 2/3.
    assert (actions != 0).mean() == pytest.approx(epsilon * 2 / 3, abs=0.01)


def test_block_and_floor_means():
    durations = [1.0] * 20 + [3.0] * 20 + [5.0]
    assert block_means(durations) == [1.0, 3.0, 5.0]
    assert floor_mean(list(range(1, 160))) == pytest.approx(sum(range(140, 160)) / 20)
    assert math.isnan(floor_mean([1.0, 2.0]))


def test_settings_change_one_profile_parameter_values_ranges_and_degrees():
    p = with_settings(CAR, ["actuation.max_wheel_angle_deg=25", "sensing.ping_period=0.05:0.07"])
    assert p.actuation.max_wheel_angle == pytest.approx(math.radians(25))
    assert p.sensing.ping_period == (0.05, 0.07)
    assert p.actuation.battery == CAR.actuation.battery
    with pytest.raises(ValueError, match="bad setting"):
        with_settings(CAR, ["actuation.nonsense=1"])


def test_a_seed_reproduces_a_calibration_run_and_the_car_full_left_crashes():
    config = WorldConfig(fidelity=CAR)
    a = drive(config, full_left_policy, 120.0, seed=3)
    assert a["durations"] == drive(config, full_left_policy, 120.0, seed=3)["durations"]
    assert a["episodes"] >= 1  # the car profile's full-lock circle reaches the wall


def test_checks_command_prints_the_acceptance_numbers(capsys):
    main(["checks", "--profile", "car", "--seeds", "1", "--minutes", "1"])
    out = capsys.readouterr().out
    assert "crashes per simulated minute" in out and "random policy: mean crash-free time" in out
