"""The calibration tool (sim_bridge/calibration.py): the original DQN's behaviour, the table's statistics."""
import math

import numpy as np
import pytest

from sim_bridge.calibration import (
    baseline_policy,
    baseline_table,
    block_means,
    drive,
    floor_mean,
    main,
    original_dqn_policy,
    standing_config,
    with_settings,
)
from sim_bridge.fidelity import CAR
from sim_bridge.world import WorldConfig


@pytest.mark.parametrize("episodes, epsilon", [(0, 0.7), (60, 0.4), (139, 0.005), (500, 0.005)])
def test_original_dqn_is_full_left_except_for_epsilon_random_actions(episodes, epsilon):
    act = original_dqn_policy(seed=0)
    actions = np.array([act(episodes, (2, 2, 2, 2, 2)) for _ in range(30000)])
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
    a = drive(config, baseline_policy("full_left", 5), 120.0, seed=3)
    assert a["durations"] == drive(config, baseline_policy("full_left", 5), 120.0, seed=3)["durations"]
    assert a["episodes"] >= 1  # the car profile's full-lock circle reaches the wall
    assert a["metrics"].forward_share == 0.0
    assert a["mean_reward"]["report_text"] <= 0.0  # turning earns nothing, nearing the wall costs


def test_baseline_table_has_every_baseline_with_metrics_and_rewards():
    table = baseline_table(WorldConfig(fidelity=CAR), seeds=1, minutes=0.5)
    assert set(table) == {"random", "full_left", "reactive"}
    assert table["full_left"]["forward_share"] == 0.0
    assert 0.2 < table["random"]["forward_share"] < 0.45  # a third of uniformly random actions
    assert {"laps", "coverage", "mean_wall_distance", "reward_original", "reward_report_text"} <= set(table["reactive"])


def test_checks_command_prints_the_acceptance_numbers(capsys):
    main(["checks", "--profile", "car", "--seeds", "1", "--minutes", "1"])
    out = capsys.readouterr().out
    assert "crashes per simulated minute" in out and "random policy: mean crash-free time" in out
    assert "car standing still" in out and "false crashes per simulated minute" in out


def test_a_standing_car_crashes_only_by_spurious_echoes():
    def standing(crosstalk):
        return standing_config(WorldConfig(fidelity=with_settings(CAR, [f"sensing.crosstalk_probability={crosstalk}"])))
    quiet, loud = standing(0), standing(0.05)
    assert drive(quiet, baseline_policy("full_left", 5), 120.0, seed=3)["episodes"] == 0  # it never reaches a wall
    assert drive(loud, baseline_policy("full_left", 5), 120.0, seed=3)["episodes"] >= 5  # 5 % of pings read short
