"""Save/load round trips for both algorithms, and refusals that leave the file untouched."""
import json
import pickle

import numpy as np
import pytest
import torch

from qpicar_ros.learning import checkpoint
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.checkpoint import CheckpointError

STATES = [(2, 2, 2, 2, 2), (1, 1, 1, 1, 1), (0, 2, 1, 2, 0), (2, 0, 2, 1, 1), (1, 2, 0, 0, 2)]
CRASH = (2, -1, 2, 2, 2)

CONFIGS = {
    "qlearning": AgentConfig(algorithm="qlearning", q_learning_rate=0.5),
    "dqn-thesis": AgentConfig(algorithm="dqn", activation="softplus"),
    "dqn-modern": AgentConfig(algorithm="dqn", dqn_mode="modern", learning_starts=20),
}


def trained(config: AgentConfig) -> AgentCore:
    core = AgentCore(config)
    for i in range(300):
        crash = i % 20 == 19
        core.act(CRASH if crash else STATES[i % len(STATES)], crash, now=i * 0.1)
    return core


def greedy_actions(core: AgentCore) -> list[int]:
    return [core.learner.greedy(core.observe(s)) for s in STATES]


@pytest.mark.parametrize("name", CONFIGS)
def test_round_trip_restores_values_counters_and_actions(tmp_path, name):
    config = CONFIGS[name]
    path = tmp_path / ("agent.npz" if config.algorithm == "qlearning" else "agent.pt")
    core = trained(config)
    core.save(path)
    loaded = AgentCore.load(path, config)
    assert (loaded.episode, loaded.steps, loaded.run_id) == (core.episode, core.steps, core.run_id)
    assert loaded.epsilon == core.epsilon
    if config.algorithm == "qlearning":
        np.testing.assert_array_equal(loaded.learner.q, core.learner.q)
        assert np.abs(core.learner.q).sum() > 0
    else:
        for k, v in core.learner.q_network.state_dict().items():
            assert torch.equal(v, loaded.learner.q_network.state_dict()[k])
        assert loaded.learner.learn_steps == core.learner.learn_steps
    # identical greedy actions after reload, and identical actions in a greedy evaluation run
    assert greedy_actions(loaded) == greedy_actions(core)
    evaluation = AgentCore.load(path, AgentConfig(**{**config.__dict__, "learn": False}))
    assert [evaluation.act(s, False) for s in STATES] == greedy_actions(core)


def test_qtable_file_is_plain_npz_with_json_metadata(tmp_path):
    path = tmp_path / "q.npz"
    trained(CONFIGS["qlearning"]).save(path)
    with np.load(path, allow_pickle=False) as data:
        assert set(data.files) == {"metadata", "q"}
        meta = json.loads(str(data["metadata"][0]))
    assert meta["kind"] == "qtable" and meta["algorithm"] == "qlearning"
    assert meta["hyperparameters"]["q_gamma"] == 0.1 and meta["state_encoding"] == 1
    assert meta["episode"] == 15 and meta["epsilon"] == pytest.approx(0.7 - 15 * 0.005)


def refused(path, config, match):
    before = path.read_bytes()
    with pytest.raises(CheckpointError, match=match):
        AgentCore.load(path, config)
    assert path.read_bytes() == before  # the file is left untouched


def test_wrong_kind_is_refused(tmp_path):
    q_path, dqn_path = tmp_path / "q.npz", tmp_path / "d.pt"
    trained(CONFIGS["qlearning"]).save(q_path)
    trained(CONFIGS["dqn-thesis"]).save(dqn_path)
    # The line names the setting that fits the file (the README's eval line once gave a DQN file to the default).
    refused(q_path, CONFIGS["dqn-thesis"], r"holds a 'qtable' checkpoint, expected 'dqn': .* algorithm qlearning")
    refused(dqn_path, CONFIGS["qlearning"], r"holds a 'dqn' checkpoint, expected 'qtable': .*agent.algorithm:=dqn")


def test_other_network_shape_or_mode_is_refused(tmp_path):
    path = tmp_path / "d.pt"
    trained(CONFIGS["dqn-thesis"]).save(path)
    refused(path, AgentConfig(algorithm="dqn", activation="relu"), "activation")
    refused(path, AgentConfig(algorithm="dqn", activation="softplus", hidden=(30,)), "hidden")
    refused(path, AgentConfig(algorithm="dqn", activation="softplus", dqn_mode="modern"), "dqn_mode")


def test_wrong_state_encoding_is_refused(tmp_path):
    path = tmp_path / "q.npz"
    core = trained(CONFIGS["qlearning"])
    meta = {**core.metadata(), "state_encoding": 99}
    checkpoint.save(path, "qtable", meta, {"q": core.learner.q})
    refused(path, CONFIGS["qlearning"], "state encoding version 99")


@pytest.mark.parametrize(
    "content",
    [b"", b"garbage, not a checkpoint\n", b"PK\x03\x04truncated zip"],
    ids=["empty", "text", "broken-zip"],
)
def test_corrupted_file_is_refused(tmp_path, content):
    path = tmp_path / "agent.npz"
    path.write_bytes(content)
    refused(path, CONFIGS["qlearning"], "not a qpicar_ros checkpoint")


def test_truncated_checkpoint_is_refused(tmp_path):
    path = tmp_path / "agent.pt"
    trained(CONFIGS["dqn-thesis"]).save(path)
    path.write_bytes(path.read_bytes()[:-200])
    refused(path, CONFIGS["dqn-thesis"], "not a qpicar_ros checkpoint")


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_foreign_npz_and_pickles_are_refused_without_running_code(tmp_path):
    npz = tmp_path / "foreign.npz"
    np.savez(npz, weights=np.ones(3))
    refused(npz, CONFIGS["qlearning"], "not a qpicar_ros checkpoint")

    class Boom:
        def __reduce__(self):
            return (exec, ("raise SystemExit('pickled code ran')",))

    evil = tmp_path / "evil.pt"
    evil.write_bytes(pickle.dumps({"metadata": "{}", "x": Boom()}))
    refused(evil, CONFIGS["dqn-thesis"], "not a qpicar_ros checkpoint")
    evil_torch = tmp_path / "evil_torch.pt"
    torch.save({"metadata": "{}", "x": Boom()}, evil_torch)
    refused(evil_torch, CONFIGS["dqn-thesis"], "not a qpicar_ros checkpoint")


def test_other_runs_file_is_not_overwritten_without_being_told(tmp_path):
    path = tmp_path / "q.npz"
    first = trained(CONFIGS["qlearning"])
    first.save(path)
    first.save(path)  # the same run may update its own file
    other = AgentCore(CONFIGS["qlearning"])
    before = path.read_bytes()
    with pytest.raises(CheckpointError, match="belongs to run"):
        other.save(path)
    assert path.read_bytes() == before
    other.save(path, overwrite=True)
    assert checkpoint.load(path)[0]["run_id"] == other.run_id


def test_unreadable_file_is_not_overwritten(tmp_path):
    path = tmp_path / "notes.npz"
    path.write_bytes(b"my notes")
    with pytest.raises(CheckpointError, match="refusing to overwrite"):
        AgentCore(CONFIGS["qlearning"]).save(path)
    assert path.read_bytes() == b"my notes"
