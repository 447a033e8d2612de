"""The modern DQN update worked by hand (Double DQN target, terminal mask, Huber, clipping); the replay buffer.

The network is 5-2-3 (ReLU) with weights set by hand, and the learner learns one transition at a time
(buffer_size = batch_size = learning_starts = 1: the mini-batch is the transition just added), so every
number below can be checked on paper:

    obs = (2, 0, 0, 0, 0), next_obs = 0
    W1 = [[1, 0, 0, 0, 0], [-1, 0, 0, 0, 0]], b1 = 0      -> hidden(obs) = relu(2, -2) = (2, 0), hidden(0) = (0, 0)
    W2 = [[1, 0], [0.5, 1], [0, 2]]
    online b2 = (1, 3, 2)   -> Q(obs) = W2 (2, 0) + b2 = (3, 4, 2),  Q(next_obs) = b2 = (1, 3, 2)
    target b2 = (5, 0.5, 4) -> Q_target(next_obs) = (5, 0.5, 4)

Double DQN: the online network picks a' = argmax (1, 3, 2) = 1, the target network rates it: 0.5. With
r = 1 and gamma = 0.5 the target is 1 + 0.5 * 0.5 = 1.25 (the target network choosing a' would give
1 + 0.5 * 5 = 3.5; the online network alone 1 + 0.5 * 3 = 2.5; a bootstrap past a terminal 1.25 instead of 1).
"""
import math

import numpy as np
import pytest
import torch

from qpicar_ros.learning.dqn import DQNConfig, DQNLearner, ReplayBuffer

OBS = np.array([2, 0, 0, 0, 0], np.float32)
NEXT_OBS = np.zeros(5, np.float32)
W1 = [[1, 0, 0, 0, 0], [-1, 0, 0, 0, 0]]
W2 = [[1, 0], [0.5, 1], [0, 2]]
ONLINE_B2 = [1, 3, 2]
TARGET_B2 = [5, 0.5, 4]
ACTION = 0  # Q(obs, 0) = 3


def weights(b2) -> dict:
    t = lambda x: torch.tensor(x, dtype=torch.float32)  # noqa: E731
    return {"network.0.weight": t(W1), "network.0.bias": t([0, 0]), "network.2.weight": t(W2),
            "network.2.bias": t(b2)}


def hand_set_learner(**kwargs) -> DQNLearner:
    config = dict(mode="modern", hidden=(2,), activation="relu", gamma=0.5, reward_scale=1.0, learning_rate=0.1,
                  buffer_size=1, batch_size=1, learning_starts=1, target_sync_steps=1000)
    dqn = DQNLearner(DQNConfig(**{**config, **kwargs}), seed=0, rng=np.random.default_rng(0))
    dqn.q_network.load_state_dict(weights(ONLINE_B2))
    dqn.target_network.load_state_dict(weights(TARGET_B2))
    assert dqn.q_values(OBS).tolist() == [3, 4, 2] and dqn.q_values(NEXT_OBS).tolist() == ONLINE_B2
    return dqn


def grads(dqn: DQNLearner) -> dict:
    """The gradients the last learning step applied (after clipping), by parameter name."""
    return {name: p.grad.tolist() for name, p in dqn.q_network.named_parameters()}


# d loss / d Q(obs, 0) = g  ->  d b2 = (g, 0, 0), d W2 = g * (first row) hidden (2, 0),
# d hidden = g * W2[0] = (g, 0), through the ReLU (unit 2 is off) -> d b1 = (g, 0), d W1 = (g, 0) x obs.
def expected_grads(g: float) -> dict:
    return {"network.0.weight": [[2 * g, 0, 0, 0, 0], [0, 0, 0, 0, 0]], "network.0.bias": [g, 0],
            "network.2.weight": [[2 * g, 0], [0, 0], [0, 0]], "network.2.bias": [g, 0, 0]}


def assert_grads(dqn: DQNLearner, g: float) -> None:
    got, want = grads(dqn), expected_grads(g)
    for name in want:
        assert np.allclose(got[name], want[name], rtol=1e-5, atol=1e-7), (name, got[name], want[name])


def test_double_dqn_target_online_net_picks_target_net_rates():
    # r = 2.5: target 2.5 + 0.5 * 0.5 = 2.75, TD error 3 - 2.75 = 0.25 (inside the Huber kink): loss 0.5 * 0.25^2.
    # The target net choosing a' gives 2.5 + 2.5 = 5 (error -2, loss 1.5); the online net alone 4 (error -1, 0.5).
    loss = hand_set_learner(learning_rate=0.0).learn(OBS, ACTION, 2.5, NEXT_OBS, terminal=False)
    assert loss == pytest.approx(0.03125, rel=1e-6)


def test_huber_loss_is_linear_beyond_one_and_its_gradient_is_the_sign():
    # r = 1: target 1.25, TD error 1.75 > 1 -> Huber loss 1.75 - 0.5 = 1.25 (squared error: 3.0625), gradient +1.
    dqn = hand_set_learner(learning_rate=0.0)
    assert dqn.learn(OBS, ACTION, 1.0, NEXT_OBS, terminal=False) == pytest.approx(1.25, rel=1e-6)
    assert_grads(dqn, 1.0)


def test_huber_loss_is_half_the_square_inside_one():
    # r = 2.5: TD error 0.25 -> gradient 0.25 (the squared error's would be 0.5).
    dqn = hand_set_learner(learning_rate=0.0)
    dqn.learn(OBS, ACTION, 2.5, NEXT_OBS, terminal=False)
    assert_grads(dqn, 0.25)


def test_terminal_transition_is_not_bootstrapped_in_modern_mode():
    # Terminal: target = r = 1, TD error 3 - 1 = 2 -> Huber 1.5 (bootstrapped it would be 1.25).
    dqn = hand_set_learner(learning_rate=0.0)
    assert dqn.learn(OBS, ACTION, 1.0, NEXT_OBS, terminal=True) == pytest.approx(1.5, rel=1e-6)
    assert dqn.buffer.terminals[0] == 1.0


def test_gradient_norm_is_clipped_to_max_grad_norm():
    # Unclipped (r = 1, g = 1): squares 2^2 + 1^2 + 2^2 + 1^2 = 10 -> norm sqrt(10); max_grad_norm 1 scales every
    # gradient by 1 / sqrt(10) (torch divides by norm + 1e-6).
    dqn = hand_set_learner(learning_rate=0.0, max_grad_norm=1.0)
    dqn.learn(OBS, ACTION, 1.0, NEXT_OBS, terminal=False)
    assert_grads(dqn, 1.0 / (math.sqrt(10.0) + 1e-6))
    norm = math.sqrt(sum(float((p.grad**2).sum()) for p in dqn.q_network.parameters()))
    assert norm == pytest.approx(1.0, rel=1e-5)


def test_gradient_below_max_grad_norm_is_left_alone():
    dqn = hand_set_learner(learning_rate=0.0, max_grad_norm=10.0)
    dqn.learn(OBS, ACTION, 1.0, NEXT_OBS, terminal=False)
    assert_grads(dqn, 1.0)


def test_one_adam_step_moves_each_weight_with_a_gradient_by_the_learning_rate():
    # Adam's first step is lr * m / (sqrt(v) + eps) with m = g, v = g^2 (bias-corrected): lr * sign(g), whatever
    # the clipping scale. Only the weights on the path of Q(obs, 0) have a gradient (all +): each drops by 0.1.
    dqn = hand_set_learner(learning_rate=0.1, max_grad_norm=1.0)
    dqn.learn(OBS, ACTION, 1.0, NEXT_OBS, terminal=False)
    got = {k: v.tolist() for k, v in dqn.q_network.state_dict().items()}
    want = {"network.0.weight": [[0.9, 0, 0, 0, 0], [-1, 0, 0, 0, 0]], "network.0.bias": [-0.1, 0],
            "network.2.weight": [[0.9, 0], [0.5, 1], [0, 2]], "network.2.bias": [0.9, 3, 2]}
    for name in want:
        assert np.allclose(got[name], want[name], atol=1e-6), (name, got[name])
    # The target network does not move until it is synced.
    assert dqn.target_network.state_dict()["network.2.bias"].tolist() == TARGET_B2


# --- the replay buffer --------------------------------------------------------------------------------------------

def transition(i: int):
    """Transition i, recognisable in every field: obs all i, action i % 3, reward i, next_obs all i + 0.5."""
    return np.full(5, i, np.float32), i % 3, float(i), np.full(5, i + 0.5, np.float32), i % 2 == 1


def filled(size: int, n: int) -> ReplayBuffer:
    buffer = ReplayBuffer(size)
    for i in range(n):
        buffer.add(*transition(i))
    return buffer


def test_buffer_wraps_around_overwriting_the_oldest():
    buffer = filled(3, 5)  # transitions 0..4 into slots 0 1 2 0 1
    assert (buffer.count, buffer.pos) == (3, 2)
    assert buffer.obs[:, 0].tolist() == [3, 4, 2]
    assert buffer.actions.tolist() == [0, 1, 2]
    assert buffer.rewards.tolist() == [3, 4, 2]
    assert buffer.next_obs[:, 0].tolist() == [3.5, 4.5, 2.5]
    assert buffer.terminals.tolist() == [1, 0, 0]


def test_sample_draws_only_filled_slots_and_keeps_transitions_whole():
    buffer = filled(10, 3)
    obs, actions, rewards, next_obs, terminals, discounts = buffer.sample(600, np.random.default_rng(1))
    i = obs[:, 0]
    assert set(i.tolist()) == {0.0, 1.0, 2.0}
    # An empty slot is all zeros, which transition 0 cannot be: its next_obs is 0.5.
    assert np.all(obs == i[:, None]) and np.all(next_obs == i[:, None] + 0.5)
    assert np.array_equal(actions, i.astype(np.int64) % 3)
    assert np.array_equal(rewards, i) and np.array_equal(terminals, (i % 2 == 1).astype(np.float32))
    assert np.all(discounts == 1.0)  # add()'s default: filled() gives none


def test_sample_after_wrap_around_covers_every_slot_and_only_live_transitions():
    buffer = filled(4, 6)  # live: 2 3 4 5
    obs = buffer.sample(400, np.random.default_rng(2))[0]
    assert set(obs[:, 0].tolist()) == {2.0, 3.0, 4.0, 5.0}


def test_sample_is_reproducible_from_the_generator_seed():
    buffer = filled(50, 50)
    a = buffer.sample(32, np.random.default_rng(7))
    b = buffer.sample(32, np.random.default_rng(7))
    c = buffer.sample(32, np.random.default_rng(8))
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0], c[0])


def test_sample_shapes_and_dtypes_feed_the_network():
    obs, actions, rewards, next_obs, terminals, discounts = filled(8, 8).sample(5, np.random.default_rng(0))
    assert obs.shape == next_obs.shape == (5, 5)
    assert actions.shape == rewards.shape == terminals.shape == discounts.shape == (5,)
    assert obs.dtype == next_obs.dtype == rewards.dtype == terminals.dtype == discounts.dtype == np.float32
    assert actions.dtype == np.int64  # torch's gather needs int64 indices
