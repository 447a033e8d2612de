"""The car learner: the car observation, the task reward, the cross-entropy search, the cem agent, n-step DQN."""
import math

import numpy as np
import pytest

from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT, STATE_SENSORS
from qpicar_ros.core.range_lineup import RangeLineup
from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.dqn import DQNConfig, DQNLearner, NStep
from qpicar_ros.learning.observation import CAR_OBSERVATION, ObservationHistory
from qpicar_ros.learning.policy_search import (
    MIN_FORWARD,
    CEMConfig,
    CrossEntropySearch,
    LinearPolicy,
    PolicySearchLearner,
    fitness,
)
from qpicar_ros.learning.reward import TASK_CRASH, TASK_FORWARD, TASK_STEP, task_reward

OPEN = (2, 2, 2, 2, 2)
CRASH = (2, -1, 2, 2, 2)
RANGES = dict(zip(STATE_SENSORS, (0.4, 1.0, 2.0, 0.3, math.inf), strict=True))
AGES = dict(zip(STATE_SENSORS, (0.0, 0.1, 0.2, 0.3, 0.45), strict=True))
N = len(STATE_SENSORS)


def cem_core(**kwargs) -> AgentCore:
    return AgentCore(AgentConfig(algorithm="cem", input="car", reward="task", **kwargs))


# --- the car observation ----------------------------------------------------------------------------------------

def test_the_car_observation_holds_ranges_previous_ranges_ages_and_actions_in_that_order():
    names = CAR_OBSERVATION.names()
    assert names[:N] == tuple(f"range.{n}" for n in STATE_SENSORS)
    assert names[N:2 * N] == tuple(f"previous_range.{n}" for n in STATE_SENSORS)
    assert names[2 * N:3 * N] == tuple(f"age.{n}" for n in STATE_SENSORS)
    assert names[3 * N:] == ("action[-1].left", "action[-1].forward", "action[-1].right",
                             "action[-2].left", "action[-2].forward", "action[-2].right")
    history = ObservationHistory()
    first = CAR_OBSERVATION.encode(RANGES, AGES, history)
    assert first.shape == (CAR_OBSERVATION.size,)
    np.testing.assert_allclose(first[:N], [0.4 / 1.5, 1.0 / 1.5, 1.0, 0.3 / 1.5, 1.0], rtol=1e-6)  # clipped at 1.5 m
    np.testing.assert_allclose(first[N:2 * N], first[:N])  # an episode's first state: no earlier ranges
    np.testing.assert_allclose(first[2 * N:3 * N], [0.0, 0.2, 0.4, 0.6, 0.9], rtol=1e-6)  # age / 0.5 s
    assert not first[3 * N:].any()  # no action yet
    history.push(first, ACTION_RIGHT)
    closer = {**RANGES, "front": 0.6}
    second = CAR_OBSERVATION.encode(closer, AGES, history)
    np.testing.assert_allclose(second[N:2 * N], first[:N])  # the previous state's ranges
    assert second[1] == pytest.approx(0.6 / 1.5)
    assert list(second[3 * N:]) == [0, 0, 1, 0, 0, 0]
    history.push(second, ACTION_FORWARD)
    third = CAR_OBSERVATION.encode(closer, AGES, history)
    assert list(third[3 * N:]) == [0, 1, 0, 0, 0, 1]  # newest first
    history.reset()
    assert not CAR_OBSERVATION.encode(closer, AGES, history)[3 * N:].any()


def test_the_ages_reach_the_observation():
    history = ObservationHistory()
    fresh = CAR_OBSERVATION.encode(RANGES, dict.fromkeys(STATE_SENSORS, 0.0), history)
    old = CAR_OBSERVATION.encode(RANGES, {**dict.fromkeys(STATE_SENSORS, 0.0), "front": 0.25}, history)
    assert old[2 * N + 1] == pytest.approx(0.5) and fresh[2 * N + 1] == 0.0
    assert np.array_equal(np.delete(old, 2 * N + 1), np.delete(fresh, 2 * N + 1))


def test_the_range_lineup_gives_each_reading_its_age_from_the_capture_stamps():
    lineup = RangeLineup(window=0.05)
    captures = {name: 1_000_000_000 - i * 100_000_000 for i, name in enumerate(STATE_SENSORS)}  # 0..0.4 s old
    for name in STATE_SENSORS:
        lineup.update(name, 1.0, captures[name])
    lineup.sonar_set(1_000_000_000, captures)
    assert lineup.ready(1_000_000_000)
    ages = lineup.ages(1_000_000_000)
    assert [round(ages[n], 3) for n in STATE_SENSORS] == [0.0, 0.1, 0.2, 0.3, 0.4]


def test_the_cem_core_sees_the_ages_it_is_given():
    core = cem_core(learn=False)
    core.learner.search.mean = np.zeros(core.learner.policy.n_params)
    w = core.learner.search.mean.reshape(3, CAR_OBSERVATION.size + 1)
    w[ACTION_RIGHT, 2 * N + 1] = 1.0  # turn right only when the front reading is old
    assert core.act(OPEN, False, RANGES, 0.0, dict.fromkeys(STATE_SENSORS, 0.0)) == ACTION_LEFT  # a tie: lowest
    assert core.act(OPEN, False, RANGES, 0.25, {**dict.fromkeys(STATE_SENSORS, 0.0), "front": 0.4}) == ACTION_RIGHT
    with pytest.raises(ValueError, match="age"):
        core.act(OPEN, False, RANGES, 0.5, None)


# --- the task reward --------------------------------------------------------------------------------------------

def test_the_task_reward_pays_time_and_forward_driving_and_charges_a_crash():
    assert task_reward(ACTION_LEFT, OPEN) == TASK_STEP == 0.5
    assert task_reward(ACTION_FORWARD, OPEN) == TASK_STEP + TASK_FORWARD > task_reward(ACTION_RIGHT, OPEN)
    assert task_reward(ACTION_FORWARD, CRASH, True) == TASK_CRASH < 0
    # a crash costs as much as 1000 forward steps (250 s of driving straight instead of turning)
    assert -TASK_CRASH == 1000 * TASK_FORWARD


# --- the search -------------------------------------------------------------------------------------------------

def test_the_search_moves_toward_higher_fitness_and_away_from_lower():
    target = np.array([1.0, -2.0, 0.5])
    for sign in (1.0, -1.0):
        search = CrossEntropySearch(CEMConfig(population=32, elite=6, noise=0.01), 3, np.random.default_rng(0))
        for _ in range(30):
            candidates = search.ask()
            search.tell(candidates, [sign * -np.sum((c - target) ** 2) for c in candidates])
        distance = np.linalg.norm(search.mean - target)
        assert (distance < 0.1) if sign > 0 else (distance > 5.0)
    assert search.generation == 30
    with pytest.raises(ValueError, match="finite"):
        search.tell(search.ask(), [math.nan] * 32)


def test_the_linear_policy_takes_the_best_score_and_the_lowest_action_on_a_tie():
    policy = LinearPolicy(2)
    assert policy.act(np.zeros(policy.n_params), np.ones(2)) == ACTION_LEFT
    weights = np.array([0, 0, 0, 0, 0, 1.0, 1.0, 0, 0])  # forward: bias 1; right: first input
    assert policy.act(weights, np.array([0.5, 0.0])) == ACTION_FORWARD
    assert policy.act(weights, np.array([2.0, 0.0])) == ACTION_RIGHT


def test_online_candidates_drive_until_a_crash_or_their_steps_and_are_judged_by_the_task():
    learner = PolicySearchLearner(CEMConfig(population=3, elite=1, candidate_steps=4), 2, np.random.default_rng(1),
                                  learning=True)
    first = learner.weights.copy()  # candidate 0 of the first population
    population = learner._population
    obs = np.zeros(2)
    for _ in range(4):  # candidate 0: four steps forward, no crash
        learner.learn(obs, ACTION_FORWARD, 0.0, obs, False)
    assert not np.array_equal(learner.weights, first)
    learner.learn(obs, ACTION_FORWARD, 0.0, obs, False)  # candidate 1: crashes on its second step
    learner.learn(obs, ACTION_FORWARD, 0.0, obs, True)
    assert learner._fitness == [pytest.approx(math.log(4)), pytest.approx(math.log(1))]
    for _ in range(4):  # candidate 2: four steps turning, no crash, but never forward: penalised
        learner.learn(obs, ACTION_LEFT, 0.0, obs, False)
    assert learner.search.generation == 1
    np.testing.assert_allclose(learner.search.mean, population[0])


def test_the_fitness_asks_for_time_between_crashes_at_a_forward_floor():
    assert fitness(600.0, 0, 0.3) == pytest.approx(math.log(600.0))  # a crash-free drive counts one crash
    assert fitness(600.0, 5, 0.3) == pytest.approx(math.log(100.0))
    assert fitness(600.0, 5, 0.3) > fitness(600.0, 9, 0.3)  # fewer crashes are better...
    assert fitness(600.0, 1, MIN_FORWARD) == fitness(600.0, 1, 0.9)  # ...and forward beyond the floor is free
    # the circle (a crash every 34 s, never forward) loses to driving forward a quarter of the time, crashing
    # every 60 s: the trap the floor is there for
    assert fitness(600.0, 600 / 34 - 1, 0.0) < fitness(600.0, 600 / 60 - 1, MIN_FORWARD)


def test_cem_learns_to_avoid_the_turn_that_crashes():
    """A toy car: a left turn while the left range is short crashes. The greedy policy must learn to avoid it."""
    core = cem_core(seed=3, cem_population=12, cem_elite=3, cem_candidate_steps=20)
    rng = np.random.default_rng(0)
    now = 0.0
    for _ in range(12 * 20 * 15):
        left_short = bool(rng.random() < 0.5)
        ranges = {**RANGES, "left": 0.2 if left_short else 2.0}
        action = core.act(OPEN, False, ranges, now, AGES)
        now += 0.25
        if action == ACTION_LEFT and left_short:
            core.act(CRASH, True, ranges, now, AGES)
            core.set_recovering(True)
            core.set_recovering(False)
    greedy = cem_core(learn=False)
    greedy.learner.search.mean = core.learner.search.mean
    short = {**RANGES, "left": 0.2}
    assert all(greedy.act(OPEN, False, short, 0.25 * i, AGES) != ACTION_LEFT for i in range(5))
    assert core.learner.search.generation >= 10


def test_a_cem_checkpoint_is_plain_npz_and_drives_the_same_after_loading(tmp_path):
    core = cem_core(learn=False)
    core.learner.search.mean = np.random.default_rng(0).standard_normal(core.learner.policy.n_params)
    path = tmp_path / "policy.npz"
    core.save(path)
    with np.load(path, allow_pickle=False) as data:
        assert sorted(data.files) == ["mean", "metadata", "std"]
    loaded = AgentCore.load(path, AgentConfig(algorithm="cem", input="car", reward="task", learn=False))
    np.testing.assert_array_equal(loaded.learner.search.mean, core.learner.search.mean)
    with pytest.raises(checkpoint.CheckpointError, match="policy"):
        AgentCore.load(path, AgentConfig(algorithm="qlearning"))
    with pytest.raises(ValueError, match="input=car"):
        AgentConfig(algorithm="cem", input="levels")


# --- n-step DQN -------------------------------------------------------------------------------------------------

def test_n_step_sums_n_discounted_rewards_and_flushes_at_a_terminal():
    n_step = NStep(3, 0.5)
    assert n_step.push("s0", 0, 1.0, "s1", False) == []
    assert n_step.push("s1", 1, 2.0, "s2", False) == []
    (first,) = n_step.push("s2", 2, 4.0, "s3", False)
    assert first == ("s0", 0, 1.0 + 0.5 * 2.0 + 0.25 * 4.0, "s3", False, 0.125)
    last = n_step.push("s3", 0, 8.0, "end", True)
    assert [(t[0], t[2], t[4], t[5]) for t in last] == [
        ("s1", 2.0 + 0.5 * 4.0 + 0.25 * 8.0, True, 0.125),  # three rewards, the third ending in the crash
        ("s2", 4.0 + 0.5 * 8.0, True, 0.25), ("s3", 8.0, True, 0.5)]


def test_n_step_needs_replay_and_reaches_the_network_input_width():
    with pytest.raises(ValueError, match="n_step"):
        DQNConfig(n_step=3)
    dqn = DQNLearner(DQNConfig(mode="modern", n_step=3, n_inputs=CAR_OBSERVATION.size), 0, np.random.default_rng(0))
    assert dqn.q_network.network[0].in_features == CAR_OBSERVATION.size
    core = AgentCore(AgentConfig(algorithm="dqn", dqn_mode="modern", input="car", n_step=3))
    assert core.learner.config.n_step == 3 and core.learner.config.n_inputs == CAR_OBSERVATION.size


def test_the_gym_env_serves_the_car_observation_with_its_own_history():
    pytest.importorskip("gymnasium")
    from sim_bridge.gym_env import QPiCarEnv

    env = QPiCarEnv(observation="car")
    first, _ = env.reset(seed=1)
    assert first.shape == env.observation_space.shape == (CAR_OBSERVATION.size,)
    assert env.observation_space.contains(first)
    assert not first[3 * N:].any()  # no action yet
    second, *_ = env.step(ACTION_RIGHT)
    np.testing.assert_allclose(second[N:2 * N], first[:N])  # the previous state's ranges
    assert list(second[3 * N:3 * N + 3]) == [0, 0, 1]
    assert (second[2 * N:3 * N] > 0).any()  # the car profile's sequential pings: some readings are old
