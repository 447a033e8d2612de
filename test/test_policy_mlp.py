"""The cem policy with a hidden layer (cem_hidden > 0): its shape, its actions, its checkpoint and its training."""
import math
import subprocess
import sys

import numpy as np
import pytest

from qpicar_ros.core.layout import ACTION_FORWARD, ACTION_LEFT, ACTION_RIGHT, STATE_SENSORS
from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.observation import CAR_OBSERVATION
from qpicar_ros.learning.policy_search import CEMConfig, LinearPolicy, MLPPolicy, make_policy
from sim_bridge import evaluation
from sim_bridge.policy_training import TrainingConfig, _save

OPEN = (2, 2, 2, 2, 2)
RANGES = dict(zip(STATE_SENSORS, (0.4, 1.0, 2.0, 0.3, math.inf), strict=True))
AGES = dict(zip(STATE_SENSORS, (0.0, 0.1, 0.2, 0.3, 0.45), strict=True))


def cem_config(**kwargs) -> AgentConfig:
    return AgentConfig(algorithm="cem", input="car", reward="task", learn=False, **kwargs)


def test_the_policy_s_parameters_are_the_linear_scores_then_the_hidden_layer_s():
    assert CAR_OBSERVATION.size == 21
    assert make_policy(21).n_params == 3 * 22 == LinearPolicy(21).n_params  # the committed policy's shape
    assert type(make_policy(21)) is LinearPolicy
    mlp = make_policy(21, 6)
    assert isinstance(mlp, MLPPolicy) and mlp.hidden == 6
    assert mlp.n_params == 3 * 22 + 6 * 22 + 3 * 6
    with pytest.raises(ValueError, match="hidden"):
        make_policy(21, -1)
    with pytest.raises(ValueError, match="hidden"):
        CEMConfig(hidden=-2)
    with pytest.raises(ValueError, match="hidden"):
        cem_config(cem_hidden=-1)


def test_the_hidden_layer_adds_a_score_the_linear_part_cannot():
    """Two inputs, two hidden units. Linear part: forward bias 1. Unit 0 = tanh(10 (x0 - 0.5)), unit 1 =
    tanh(10 (x1 - 0.5)); right scores 2 (unit 0 + unit 1): right only when both inputs are above 0.5 (an AND,
    which no affine score of x0 and x1 against a constant forward bias gives with these actions)."""
    policy = MLPPolicy(2, 2)
    linear = np.zeros((3, 3))
    linear[ACTION_FORWARD, 2] = 1.0
    hidden = np.array([[10.0, 0.0, -5.0], [0.0, 10.0, -5.0]])
    out = np.zeros((3, 2))
    out[ACTION_RIGHT] = [2.0, 2.0]
    weights = np.concatenate([linear.ravel(), hidden.ravel(), out.ravel()])
    assert weights.size == policy.n_params
    acts = {x: policy.act(weights, np.array(x)) for x in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0))}
    assert acts == {(0.0, 0.0): ACTION_FORWARD, (1.0, 0.0): ACTION_FORWARD, (0.0, 1.0): ACTION_FORWARD,
                    (1.0, 1.0): ACTION_RIGHT}
    # the scores themselves: linear bias plus 2 tanh(5) + 2 tanh(5) for right at (1, 1)
    np.testing.assert_allclose(policy.scores(weights, np.array([1.0, 1.0])), [0.0, 1.0, 4 * math.tanh(5.0)])
    # with the output layer at zero it drives as the linear policy of its first weights
    weights[-6:] = 0.0
    linear[ACTION_LEFT, 0] = 3.0
    weights[:9] = linear.ravel()
    for x in ((0.0, 0.0), (1.0, 0.0), (0.2, 0.9)):
        assert policy.act(weights, np.array(x)) == LinearPolicy(2).act(weights[:9], np.array(x))
    assert policy.act(weights, np.array([1.0, 0.0])) == ACTION_LEFT


def _drive_actions(core: AgentCore) -> list[int]:
    fronts = (0.2, 0.5, 0.9, 1.4, 0.3, 2.0)
    return [core.act(OPEN, False, {**RANGES, "front": f}, 0.25 * i, AGES) for i, f in enumerate(fronts)]


def test_a_hidden_layer_checkpoint_records_its_count_and_drives_the_same_after_loading(tmp_path):
    core = AgentCore(cem_config(cem_hidden=4))
    weights = np.random.default_rng(0).standard_normal(core.learner.policy.n_params)
    core.learner.search.mean = weights
    path = tmp_path / "policy.npz"
    core.save(path)
    with np.load(path, allow_pickle=False) as data:
        assert sorted(data.files) == ["mean", "metadata", "std"]
    meta, payload = checkpoint.load(path, "policy")
    assert meta["hyperparameters"]["cem_hidden"] == 4 and payload["mean"].shape == (3 * 22 + 4 * 22 + 3 * 4,)
    loaded = AgentCore.load(path, cem_config(cem_hidden=4))
    assert isinstance(loaded.learner.policy, MLPPolicy) and loaded.learner.policy.hidden == 4
    np.testing.assert_array_equal(loaded.learner.search.mean, weights)
    actions = _drive_actions(loaded)
    fresh = AgentCore(cem_config(cem_hidden=4))
    fresh.learner.search.mean = weights.copy()
    assert actions == _drive_actions(fresh)
    assert len(set(actions)) > 1  # the weights drive more than one action over these fronts: a real comparison
    # evaluate reads the count from the file: the agent parameters it builds carry it
    assert evaluation.policy_overrides(str(path))["cem_hidden"] == 4


def test_a_checkpoint_loads_only_with_its_own_hidden_count(tmp_path):
    path = tmp_path / "policy.npz"
    AgentCore(cem_config(cem_hidden=3)).save(path)
    with pytest.raises(checkpoint.CheckpointError, match=r"cem_hidden: file 3, asked 0"):
        AgentCore.load(path, cem_config())
    with pytest.raises(checkpoint.CheckpointError, match=r"cem_hidden: file 3, asked 5"):
        AgentCore.load(path, cem_config(cem_hidden=5))
    linear = tmp_path / "linear.npz"
    AgentCore(cem_config()).save(linear)
    with pytest.raises(checkpoint.CheckpointError, match=r"cem_hidden: file 0, asked 2"):
        AgentCore.load(linear, cem_config(cem_hidden=2))


def test_a_linear_checkpoint_written_before_cem_hidden_still_loads_as_the_linear_policy(tmp_path):
    core = AgentCore(cem_config())
    core.learner.search.mean = np.random.default_rng(1).standard_normal(core.learner.policy.n_params)
    payload, learner_meta = core.learner.state()
    meta = {**core.metadata(), **learner_meta}
    del meta["hyperparameters"]["cem_hidden"]  # as every checkpoint before the field was written
    path = tmp_path / "old.npz"
    checkpoint.save(path, "policy", meta, payload)
    assert "cem_hidden" not in checkpoint.load(path)[0]["hyperparameters"]
    loaded = AgentCore.load(path, cem_config())
    assert type(loaded.learner.policy) is LinearPolicy
    np.testing.assert_array_equal(loaded.learner.search.mean, core.learner.search.mean)
    assert "cem_hidden" not in evaluation.policy_overrides(str(path))  # evaluate: the default, linear
    with pytest.raises(checkpoint.CheckpointError, match=r"cem_hidden: file 0, asked 6"):
        AgentCore.load(path, cem_config(cem_hidden=6))


def test_the_trainer_builds_its_drives_and_its_checkpoint_with_the_hidden_count(tmp_path):
    config = TrainingConfig(hidden=5)
    assert config.cem().hidden == 5 and config.agent()["cem_hidden"] == 5
    assert TrainingConfig().agent()["cem_hidden"] == 0  # the default: the committed linear policy
    core = AgentCore(cem_config(cem_hidden=5))
    weights = np.arange(core.learner.policy.n_params, dtype=float) / 100.0
    _save(tmp_path / "policy.npz", config.agent(), weights, core.learner.search, overwrite=False)
    loaded = AgentCore.load(tmp_path / "policy.npz", cem_config(cem_hidden=5))
    np.testing.assert_array_equal(loaded.learner.search.mean, weights)


def test_the_agent_loads_and_drives_a_hidden_layer_checkpoint_without_torch(tmp_path):
    path = tmp_path / "policy.npz"
    core = AgentCore(cem_config(cem_hidden=3))
    core.learner.search.mean = np.linspace(-1.0, 1.0, core.learner.policy.n_params)
    core.save(path)
    code = (
        "import sys\n"
        "inf = float('inf')  # the repr of RANGES' open reading\n"
        "from qpicar_ros.learning.agent import AgentConfig, AgentCore\n"
        f"core = AgentCore.load({str(path)!r}, AgentConfig(algorithm='cem', input='car', reward='task', "
        "learn=False, cem_hidden=3))\n"
        f"print(core.act({OPEN!r}, False, {RANGES!r}, 0.0, {AGES!r}), 'torch' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == [str(core.act(OPEN, False, RANGES, 0.0, AGES)), "False"]


def test_the_card_s_command_line_names_the_hidden_count_only_when_there_is_one():
    from sim_bridge.car_results import training_command

    config = {"budget_minutes": 30.0, "workers": 2, "seed": 0}
    assert "--hidden" not in training_command(config) and "--hidden" not in training_command({**config, "hidden": 0})
    assert training_command({**config, "hidden": 6}).endswith(" --hidden 6")
