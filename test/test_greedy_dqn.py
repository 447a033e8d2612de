"""A greedy DQN without torch (issue 23): torch_file reads a torch.save file as torch.load does, and GreedyQNetwork
chooses the torch network's actions, observation by observation and over a whole evaluation drive."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from qpicar_ros.learning import checkpoint, dqn, torch_file
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.greedy_dqn import GreedyQNetwork
from sim_bridge import evaluation

ROOT = Path(__file__).resolve().parents[1]
TRAINED = ROOT / "docs/results/online/forward/runs/dqn_car_forward/seed0/checkpoint.pt"  # modern, car, 64-64
RAN = []  # what a refused pickle would have run


def record(what):
    RAN.append(what)


def same_as_torch(ours, theirs) -> bool:
    """torch_file's object equals torch.load's: the same containers, keys and values, each tensor's exact bytes."""
    if isinstance(theirs, torch.Tensor):
        return (isinstance(ours, np.ndarray) and ours.shape == tuple(theirs.shape)
                and ours.dtype == theirs.numpy().dtype and ours.tobytes() == theirs.numpy().tobytes())
    if isinstance(theirs, dict):
        return (type(ours) is type(theirs) and list(ours) == list(theirs)
                and all(same_as_torch(ours[k], theirs[k]) for k in theirs))
    if isinstance(theirs, list | tuple):
        return (type(ours) is type(theirs) and len(ours) == len(theirs)
                and all(same_as_torch(a, b) for a, b in zip(ours, theirs, strict=True)))
    return type(ours) is type(theirs) and ours == theirs


def trained_modern(tmp_path) -> Path:
    """A modern DQN that took gradient steps, so its file holds Adam's state (step counters, moments)."""
    core = AgentCore(AgentConfig(algorithm="dqn", dqn_mode="modern", learning_starts=20, batch_size=8))
    for i in range(120):
        crash = i % 20 == 19
        core.act((2, -1, 2, 2, 2) if crash else (i % 3, 2, 1, 2, (i // 3) % 3), crash, now=i * 0.1)
    path = tmp_path / "modern.pt"
    core.save(path)
    return path


def test_torch_file_reads_what_torch_load_reads(tmp_path):
    for path in (trained_modern(tmp_path), TRAINED):
        assert same_as_torch(torch_file.read(path), torch.load(path, map_location="cpu", weights_only=True))


class Runs:
    def __reduce__(self):
        return record, ("ran",)


def test_torch_file_refuses_any_other_global_without_running_it(tmp_path):
    path = tmp_path / "foreign.pt"
    torch.save({"metadata": "{}", "policy": Runs()}, path)
    with pytest.raises(torch_file.Unsupported, match="global"):
        torch_file.read(path)
    with pytest.raises(checkpoint.CheckpointError):  # and torch.load (weights_only) refuses it after
        checkpoint.load(path, tensors=False)
    assert RAN == []
    with pytest.raises(torch_file.Unsupported):
        torch_file.read(tmp_path)  # not a file


def greedy_and_torch(config: AgentConfig, path: Path) -> tuple[GreedyQNetwork, torch.nn.Module]:
    meta, payload = checkpoint.load(path, "dqn", tensors=False)
    greedy = GreedyQNetwork(config.dqn_config())
    greedy.restore(payload, meta)
    _, tensors = checkpoint.load(path, "dqn")
    network = dqn.QNetwork(config.hidden, config.activation, greedy.config.n_inputs)
    network.load_state_dict(tensors["policy"])  # as DQNLearner.restore
    return greedy, network


@pytest.mark.parametrize("which", ["trained car 64-64", "untrained levels 15"])
def test_the_greedy_network_chooses_the_torch_networks_action(tmp_path, which):
    if which.startswith("trained"):
        config, path = AgentConfig(algorithm="dqn", dqn_mode="modern", input="car", hidden=(64, 64)), TRAINED
    else:
        config, path = AgentConfig(algorithm="dqn"), tmp_path / "untrained.pt"
        AgentCore(config).save(path)
    greedy, network = greedy_and_torch(config, path)
    rng, finer = np.random.default_rng(23), 0
    for _ in range(1500):
        obs = (rng.random(greedy.config.n_inputs) * rng.choice([1.0, 2.0, 3.0])).astype(np.float32)
        q_torch = dqn.q_values(network, obs)
        q, bound = greedy.q_values_and_bound(obs)
        assert np.all(np.abs(q.astype(np.float64) - q_torch) <= bound)
        np.testing.assert_allclose(q, q_torch, rtol=1e-5, atol=1e-4)
        assert greedy.greedy(obs) == int(np.argmax(q_torch))
        passes = greedy.float32_pass(obs)
        proved = greedy.proved_action(obs, passes)  # the finer bound alone, on every observation
        assert proved in (None, int(np.argmax(q_torch)))
        finer += proved is not None and not first_test_proves(*passes[-1])
    assert greedy.torch_actions < 15  # near ties only
    if which.startswith("trained"):
        assert finer > 0  # the finer bound was put to the test


def first_test_proves(q, bound) -> bool:
    best = int(np.argmax(q))
    return all(q[best] - q[j] > 2.0 * (bound[best] + bound[j]) for j in range(len(q)) if j != best)


def test_at_the_boundary_between_two_actions_the_greedy_network_still_chooses_torchs():
    """Bisected to where torch's argmax changes: there numpy's own argmax is often not torch's; greedy's always is."""
    config = AgentConfig(algorithm="dqn", dqn_mode="modern", input="car", hidden=(64, 64))
    greedy, network = greedy_and_torch(config, TRAINED)

    def torch_action(obs):
        return int(np.argmax(dqn.q_values(network, obs)))

    rng, pairs, numpy_wrong = np.random.default_rng(5), 0, 0
    while pairs < 50:
        a, b = (rng.random((2, greedy.config.n_inputs)) * 2.0).astype(np.float32)
        if torch_action(a) == torch_action(b):
            continue
        pairs += 1
        for _ in range(40):
            middle = ((a + b) / 2.0).astype(np.float32)
            assert greedy.greedy(middle) == torch_action(middle)
            numpy_wrong += int(np.argmax(greedy.q_values(middle))) != torch_action(middle)
            a, b = (middle, b) if torch_action(middle) == torch_action(a) else (a, middle)
    assert numpy_wrong > 0  # the test bites: a plain numpy argmax would fail it


def test_a_near_tie_and_an_unbounded_activation_are_torchs_call(tmp_path):
    config = AgentConfig(algorithm="dqn")
    core = AgentCore(config)
    with torch.no_grad():
        last = core.learner.q_network.network[-1]
        last.weight[:] = last.weight[0]  # every action's Q-value the same: a tie
        last.bias[:] = last.bias[0]
    core.save(tmp_path / "tie.pt")
    greedy, network = greedy_and_torch(config, tmp_path / "tie.pt")
    obs = np.ones(5, dtype=np.float32)
    assert greedy.greedy(obs) == int(np.argmax(dqn.q_values(network, obs))) and greedy.torch_actions == 1
    config = AgentConfig(algorithm="dqn", activation="tanh")
    AgentCore(config).save(tmp_path / "tanh.pt")
    greedy, network = greedy_and_torch(config, tmp_path / "tanh.pt")
    obs = np.array([2, 1, 0, -1, 2], dtype=np.float32)
    assert greedy.greedy(obs) == int(np.argmax(dqn.q_values(network, obs))) and greedy.torch_actions == 1


def test_only_a_greedy_agent_acts_without_torch_the_learning_one_is_the_torch_learner(tmp_path):
    path = trained_modern(tmp_path)
    config = AgentConfig(algorithm="dqn", dqn_mode="modern", learning_starts=20, batch_size=8)
    assert isinstance(AgentCore.load(path, config).learner, dqn.DQNLearner)
    assert isinstance(AgentCore.load(path, AgentConfig(**{**config.__dict__, "learn": False})).learner,
                      GreedyQNetwork)


def test_an_evaluation_drive_is_the_torch_networks_drive(monkeypatch):
    agent = evaluation.policy_overrides(str(TRAINED))
    fast = evaluation.drive(agent, 100, 300.0)
    monkeypatch.setattr(GreedyQNetwork, "greedy", GreedyQNetwork._torch_greedy)  # every action torch's
    through_torch = evaluation.drive(agent, 100, 300.0)
    fast.pop("cpu_s"), through_torch.pop("cpu_s")
    assert fast == through_torch and fast["crashes"] > 0


def test_a_greedy_evaluation_without_near_ties_imports_no_torch(tmp_path):
    path = tmp_path / "untrained.pt"
    AgentCore(AgentConfig(algorithm="dqn", learn=False)).save(path)  # as scripts/bench_start_eval.py's
    code = ("import sys\nfrom sim_bridge import evaluation\n"
            f"run = evaluation.drive(evaluation.policy_overrides({str(path)!r}), 100, 60.0)\n"
            "assert run['crashes'] > 0 and 'torch' not in sys.modules, sorted(sys.modules)\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=120)
