"""The DQN: network shape, the thesis update by hand, terminal targets, modern mode, inputs, seeding."""
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

from qpicar_ros.learning import optim
from qpicar_ros.learning.agent import AgentConfig, AgentCore
from qpicar_ros.learning.dqn import DQNConfig, DQNLearner
from qpicar_ros.learning.observation import range_vector

OPEN = (2, 2, 2, 2, 2)
NEAR = (1, 1, 1, 1, 1)
CRASH = (2, -1, 2, 2, 2)


def learner(**kwargs) -> DQNLearner:
    return DQNLearner(DQNConfig(**kwargs), seed=0, rng=np.random.default_rng(0))


@pytest.mark.parametrize("activation, layer", [("relu", torch.nn.ReLU), ("tanh", torch.nn.Tanh),
                                               ("softplus", torch.nn.Softplus)])
def test_network_is_5_hidden_3_with_the_chosen_activation(activation, layer):
    net = learner(activation=activation).q_network.network
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(5, 15), (15, 3)]
    assert isinstance(net[1], layer)
    assert len(learner(hidden=(8, 4)).q_network.network) == 5  # two hidden layers


def test_thesis_step_is_one_sgd_step_on_the_squared_td_error():
    dqn = learner(learning_rate=0.1, gamma=0.3, reward_scale=1.0)
    obs, next_obs = np.full(5, 2.0, np.float32), np.ones(5, np.float32)
    before = {k: v.clone() for k, v in dqn.q_network.state_dict().items()}
    # expected: the same step done by hand on a copy
    net = type(dqn.q_network)((15,), "relu")
    net.load_state_dict(before)
    target = 1.5 + 0.3 * dqn.target_network(torch.from_numpy(next_obs)).max().item()
    loss = (net(torch.from_numpy(obs))[1] - target) ** 2
    loss.backward()
    expected = {k: before[k] - 0.1 * p.grad for k, p in zip(before, net.parameters(), strict=True)}

    got_loss = dqn.learn(obs, 1, 1.5, next_obs, terminal=False)
    assert got_loss == pytest.approx(loss.item(), rel=1e-5)
    for k, v in dqn.q_network.state_dict().items():
        assert torch.allclose(v, expected[k], atol=1e-6)


def test_terminal_target_ignores_the_next_state():
    dqn = learner(learning_rate=0.0, reward_scale=1.0)  # lr 0: the loss shows the target without moving
    obs = np.ones(5, np.float32)
    q_taken = dqn.q_values(obs)[0]
    loss = dqn.learn(obs, 0, -3.0, np.full(5, 2.0, np.float32), terminal=True)
    assert loss == pytest.approx((q_taken + 3.0) ** 2, rel=1e-5)


def test_target_network_syncs_every_n_steps():
    dqn = learner(target_sync_steps=3)
    obs = np.ones(5, np.float32)
    for i in range(1, 7):
        dqn.learn(obs, 0, 1.0, obs, terminal=False)
        same = all(torch.equal(a, b) for a, b in zip(dqn.q_network.state_dict().values(),
                                                        dqn.target_network.state_dict().values(), strict=True))
        assert same == (i % 3 == 0)


def test_modern_mode_waits_for_learning_starts_then_trains_with_adam():
    dqn = learner(mode="modern", learning_starts=10, batch_size=4)
    assert isinstance(dqn.optimizer, optim.Adam)
    obs = np.ones(5, np.float32)
    losses = [dqn.learn(obs, i % 3, 1.0, obs, terminal=False) for i in range(12)]
    assert losses[:9] == [None] * 9 and all(isinstance(x, float) for x in losses[9:])
    assert dqn.buffer.count == 12


def test_train_frequency_steps_every_kth_transition_and_keeps_its_phase_across_a_checkpoint():
    dqn = learner(mode="modern", learning_starts=4, batch_size=4, train_frequency=3)
    obs = np.ones(5, np.float32)
    stepped = [dqn.learn(obs, i % 3, 1.0, obs, terminal=False) is not None for i in range(1, 13)]
    assert stepped == [i >= 4 and i % 3 == 0 for i in range(1, 13)] and dqn.learn_steps == 3
    payload, meta = dqn.state()
    resumed = learner(mode="modern", learning_starts=4, batch_size=4, train_frequency=3)
    resumed.restore(payload, {**meta, "steps": 12})  # AgentCore's metadata counts the learned transitions
    resumed.buffer = dqn.buffer
    assert [resumed.learn(obs, 0, 1.0, obs, terminal=False) is not None for _ in range(3)] == [False, False, True]
    with pytest.raises(ValueError, match="train_frequency"):
        learner(mode="thesis", train_frequency=2)


def test_range_input_is_normalised_with_rep117_infinities():
    v = range_vector({"left_diag": 1.275, "front": math.inf, "right_diag": -math.inf, "left": 9.0, "right": 0.0})
    assert v.tolist() == pytest.approx([0.5, 1.0, 0.0, 1.0, 0.0])


def test_ranges_input_feeds_the_network_and_needs_ranges():
    core = AgentCore(AgentConfig(algorithm="dqn", input="ranges"))
    ranges = {"left_diag": 0.5, "front": 1.0, "right_diag": 0.5, "left": 0.3, "right": 0.3}
    assert core.act(OPEN, False, ranges, now=0.0) in (0, 1, 2)
    with pytest.raises(ValueError, match="ranges"):
        core.act(OPEN, False, None, now=0.1)


def run(config: AgentConfig, n: int = 300):
    core = AgentCore(config)
    actions = [core.act(CRASH if i % 25 == 24 else (OPEN if i % 3 else NEAR), i % 25 == 24, now=i * 0.1)
               for i in range(n)]
    core.learn_pending()
    return actions, core.learner.q_network.state_dict()


@pytest.mark.parametrize("mode", ["thesis", "modern"])
def test_same_seed_gives_same_actions_and_weights(mode):
    config = AgentConfig(algorithm="dqn", dqn_mode=mode, learning_starts=50, seed=5)
    (a1, w1), (a2, w2) = run(config), run(config)
    assert a1 == a2
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    a3, w3 = run(AgentConfig(algorithm="dqn", dqn_mode=mode, learning_starts=50, seed=6))
    assert a3 != a1 and not torch.equal(w3["network.0.weight"], w1["network.0.weight"])


def test_crash_transition_is_learned_terminal_through_the_core():
    core = AgentCore(AgentConfig(algorithm="dqn", epsilon_start=0.0, epsilon_min=0.0))
    core.act(OPEN, False, now=0.0)
    core.act(CRASH, True, now=1.0)
    assert core.steps == 1 and core.episode == 1
    assert not math.isnan(core.stats().loss)


@pytest.mark.parametrize(("ours", "theirs"), [(optim.SGD, torch.optim.SGD), (optim.Adam, torch.optim.Adam)])
def test_optimisers_update_bit_for_bit_as_torch_optim_and_share_its_state_dicts(ours, theirs):
    def net():
        torch.manual_seed(3)
        return torch.nn.Sequential(torch.nn.Linear(5, 15), torch.nn.ReLU(), torch.nn.Linear(15, 3))

    a, b = net(), net()
    opt_a, opt_b = ours(a.parameters(), lr=0.01), theirs(b.parameters(), lr=0.01)
    gen = torch.Generator().manual_seed(4)

    def train(steps):
        for _ in range(steps):
            x = torch.randn(8, 5, generator=gen)
            for model, opt in ((a, opt_a), (b, opt_b)):
                opt.zero_grad()
                model(x).pow(2).mean().backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 0.5)
                opt.step()

    train(40)
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))
    mine, torchs = opt_a.state_dict(), opt_b.state_dict()
    assert mine["param_groups"] == torchs["param_groups"] and mine["state"].keys() == torchs["state"].keys()
    assert all(torch.equal(mine["state"][i][k], torchs["state"][i][k]) for i in mine["state"] for k in mine["state"][i])
    # Each loads the other's state dict (old checkpoints hold torch.optim's) and the updates stay identical.
    opt_a.load_state_dict(torchs)
    opt_b.load_state_dict(mine)
    train(10)
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))


@pytest.mark.parametrize("max_norm", [0.05, 1e3])  # clipped, and left as it is
def test_gradient_clipping_is_torchs_bit_for_bit(max_norm):
    torch.manual_seed(5)
    nets = [torch.nn.Sequential(torch.nn.Linear(5, 15), torch.nn.ReLU(), torch.nn.Linear(15, 3)) for _ in range(2)]
    nets[1].load_state_dict(nets[0].state_dict())
    x = torch.randn(8, 5)
    for net in nets:
        net(x).pow(2).mean().backward()
    unclipped = [p.grad.clone() for p in nets[0].parameters()]
    optim.clip_grad_norm(nets[0].parameters(), max_norm)
    torch.nn.utils.clip_grad_norm_(nets[1].parameters(), max_norm)
    assert all(torch.equal(p.grad, q.grad) for p, q in zip(nets[0].parameters(), nets[1].parameters(), strict=True))
    changed = [not torch.equal(p.grad, g) for p, g in zip(nets[0].parameters(), unclipped, strict=True)]
    assert all(changed) if max_norm < 1.0 else not any(changed)


def test_a_dqn_never_imports_torch_dynamo():
    """torch.optim imports torch._dynamo on its first optimiser: seconds of the agent's start-up (issue 23)."""
    code = ("import sys, numpy as np\n"
            "from qpicar_ros.learning.dqn import DQNConfig, DQNLearner\n"
            "for mode in ('thesis', 'modern'):\n"
            "    d = DQNLearner(DQNConfig(mode=mode, learning_starts=2, batch_size=2), 0, np.random.default_rng(0))\n"
            "    o = np.ones(5, np.float32)\n"
            "    [d.learn(o, 1, 1.0, o, False) for _ in range(3)]\n"
            "    d.restore(*d.state())\n"
            "print('torch._dynamo' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
