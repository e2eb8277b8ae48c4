"""MADDPG's update maths on small hand-made batches."""

import copy

import numpy as np
import pytest
import torch
from torch import nn

from igx_lite.errors import ConfigError
from igx_lite.maddpg import (MADDPG, MADDPGConfig, StackedMLP, clip_grad_norm_per_agent, gumbel_max_onehot,
                             gumbel_softmax, soft_update)

OBS_DIMS = (4, 4, 3)  # three small agents, the last one's observation padded by one zero
N_ACTIONS = 5


def small_learner(**changes):
    return MADDPG(OBS_DIMS, N_ACTIONS, MADDPGConfig(hidden=8, **changes), seed=0)


def batch(B=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(B, 3, 4, generator=g)
    obs[:, 2, 3] = 0.0  # padding
    next_obs = torch.randn(B, 3, 4, generator=g)
    next_obs[:, 2, 3] = 0.0
    actions = torch.randint(0, N_ACTIONS, (B, 3), generator=g)
    rewards = torch.randn(B, 3, generator=g)
    return obs, actions, rewards, next_obs


def test_stacked_mlp_is_one_independent_mlp_per_agent():
    net = StackedMLP(3, [4, 8, 8, 5], torch.Generator().manual_seed(0))
    x = torch.randn(3, 7, 4)
    out = net(x)
    for i in range(3):
        layers = []
        for k, (w, b) in enumerate(net.layers):
            lin = nn.Linear(4 if k == 0 else 8, w.shape[2])
            lin.weight.data, lin.bias.data = w[i].T.clone(), b[i, 0].clone()
            layers += [lin, nn.ReLU()]
        torch.testing.assert_close(nn.Sequential(*layers[:-1])(x[i]), out[i])
    np.testing.assert_allclose(net.numpy_forward(x[:, 0].numpy()), out[:, 0].detach().numpy(), rtol=1e-5, atol=1e-6)


def test_critic_target_is_reward_plus_discounted_target_q_of_target_actions():
    m = small_learner(gamma=0.9)
    obs, actions, rewards, next_obs = batch()
    state = m.generator.get_state()
    y = m.critic_targets(rewards, next_obs)  # (A, B)
    # By hand: the same Gumbel draw, target actors' one-hot actions, every target critic on (O', a').
    m.generator.set_state(state)
    logits = m.target_actors(next_obs.transpose(0, 1))
    a_next = gumbel_max_onehot(logits, m.generator)  # (A, B, n)
    O_next = torch.cat([next_obs[:, 0], next_obs[:, 1], next_obs[:, 2, :3]], dim=1)  # padding dropped
    joint = torch.cat([O_next, a_next[0], a_next[1], a_next[2]], dim=1)
    for i in range(3):
        q = m.target_critics(joint.expand(3, -1, -1))[i, :, 0]
        torch.testing.assert_close(y[i], rewards[:, i] + 0.9 * q)


def test_the_joint_view_drops_the_padding():
    m = small_learner()
    obs = torch.arange(2 * 3 * 4, dtype=torch.float32).view(2, 3, 4)
    O = m.joint_view(obs)
    assert O.shape == (2, 11)
    torch.testing.assert_close(O[0], torch.tensor([0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10], dtype=torch.float32))


def test_straight_through_gumbel_softmax_is_one_hot_forward_with_soft_gradients():
    logits = torch.randn(3, 50, N_ACTIONS, requires_grad=True)
    g = torch.Generator().manual_seed(1)
    sample = gumbel_softmax(logits, g)
    assert torch.all(sample.detach().sum(-1) == 1) and set(sample.detach().unique().tolist()) <= {0.0, 1.0}
    (sample * torch.randn_like(sample)).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_gumbel_max_samples_the_softmax_policy():
    logits = torch.tensor([[2.0, 0.0, -1.0, 0.5, 0.0]]).expand(20000, -1)
    counts = gumbel_max_onehot(logits, torch.Generator().manual_seed(0)).mean(0)
    torch.testing.assert_close(counts, torch.softmax(logits[0], -1), atol=0.015, rtol=0)


def test_actor_gradient_is_nonzero_for_every_agent_and_flows_only_into_its_own_actor():
    m = small_learner()
    obs, actions, _, _ = batch(B=32)
    onehot = nn.functional.one_hot(actions, N_ACTIONS).float()
    for i in range(3):
        m.actors.zero_grad()
        m.critics.zero_grad()
        m.actor_loss(obs, onehot)[i].backward()
        for p in m.actors.parameters():
            grads = p.grad.flatten(1).abs().sum(1)
            assert grads[i] > 0, f"agent {i}'s actor gets no gradient from its loss"
            assert torch.all(grads[torch.arange(3) != i] == 0), "another agent's actor moved"


def test_the_actor_loss_uses_the_buffer_actions_of_the_other_agents():
    m = small_learner()
    obs, actions, _, _ = batch(B=16)
    onehot = nn.functional.one_hot(actions, N_ACTIONS).float()
    state = m.generator.get_state()
    base = m.actor_loss(obs, onehot).detach()
    changed = onehot.clone()
    changed[:, 1] = nn.functional.one_hot((actions[:, 1] + 1) % N_ACTIONS, N_ACTIONS).float()
    m.generator.set_state(state)
    after = m.actor_loss(obs, changed).detach()
    assert after[1] == pytest.approx(base[1].item()), "agent 1's own buffer action must not matter to its loss"
    assert after[0] != base[0] and after[2] != base[2], "others' losses read agent 1's buffer action"


def test_an_update_moves_actors_and_critics_but_not_the_targets():
    m = small_learner()
    before = copy.deepcopy(m.state_dict())
    stats = m.update(*batch(B=32))
    for key in ("critic_loss", "actor_loss", "critic_grad_norm", "actor_grad_norm"):
        assert stats[key].shape == (3,) and np.all(np.isfinite(stats[key]))
    for name in ("actors", "critics"):
        assert any(not torch.equal(before[name][k], v) for k, v in getattr(m, name).state_dict().items())
    for name in ("target_actors", "target_critics"):
        assert all(torch.equal(before[name][k], v) for k, v in getattr(m, name).state_dict().items())


def test_soft_update_moves_targets_by_tau_towards_the_online_networks():
    g = torch.Generator().manual_seed(0)
    online, target = StackedMLP(2, [3, 4, 1], g), StackedMLP(2, [3, 4, 1], g)
    old = [p.detach().clone() for p in target.parameters()]
    soft_update(target, online, tau=0.25)
    for t, o, p in zip(target.parameters(), old, online.parameters()):
        torch.testing.assert_close(t, 0.75 * o + 0.25 * p)
    soft_update(target, online, tau=1.0)
    for t, p in zip(target.parameters(), online.parameters()):
        torch.testing.assert_close(t, p)


def test_clipping_is_torchs_global_norm_clip_applied_to_each_agent_separately():
    g = torch.Generator().manual_seed(0)
    net = StackedMLP(3, [4, 6, 2], g)
    for k, p in enumerate(net.parameters()):
        p.grad = torch.randn(p.shape, generator=g) * torch.tensor([0.01, 1.0, 10.0]).view(3, *[1] * (p.dim() - 1))
    per_agent = [[p.grad[i].clone().requires_grad_() for p in net.parameters()] for i in range(3)]
    norms = clip_grad_norm_per_agent(list(net.parameters()), max_norm=0.5)
    for i in range(3):
        params = [torch.zeros_like(t, requires_grad=True) for t in per_agent[i]]
        for p, t in zip(params, per_agent[i]):
            p.grad = t.detach().clone()
        expected_norm = torch.nn.utils.clip_grad_norm_(params, 0.5)
        torch.testing.assert_close(norms[i], expected_norm)
        for p, q in zip(net.parameters(), params):
            torch.testing.assert_close(p.grad[i], q.grad)
    assert norms[0] < 0.5 and norms[2] > 0.5  # one agent left alone, one clipped


def test_numpy_acting_sees_the_latest_weights_after_an_update():
    m = small_learner()
    obs = np.random.default_rng(0).normal(size=(3, 4)).astype(np.float32)
    m.act(obs)  # creates the numpy views
    m.update(*batch(B=32))
    logits = m.actors(torch.from_numpy(obs).unsqueeze(1)).squeeze(1).detach().numpy()
    np.testing.assert_array_equal(m.act(obs), logits.argmax(1))


def test_greedy_acting_is_deterministic_and_sampling_follows_the_rng():
    m = small_learner()
    obs = np.random.default_rng(0).normal(size=(3, 4)).astype(np.float32)
    assert np.array_equal(m.act(obs), m.act(obs))
    a = [m.act(obs, np.random.default_rng(5)) for _ in range(2)]
    assert np.array_equal(a[0], a[1])
    draws = np.array([m.act(obs, np.random.default_rng(k)) for k in range(200)])
    assert len(np.unique(draws[:, 0])) > 1, "sampled actions should vary"


@pytest.mark.parametrize("field, value", [("tau", 0.0), ("gamma", 1.5), ("batch_size", 0), ("lr_actor", -1.0), ("update_every", 2.5)])
def test_bad_hyperparameters_raise_a_clear_error(field, value):
    with pytest.raises(ConfigError, match=field):
        MADDPGConfig(**{field: value})


def test_a_copied_learner_acts_with_its_own_weights():
    m = small_learner()
    obs = np.random.default_rng(0).normal(size=(3, 4)).astype(np.float32)
    m.act(obs)  # builds the numpy views
    twin = copy.deepcopy(m)
    with torch.no_grad():
        for p in twin.actors.parameters():
            p.mul_(-3.0)
    logits = twin.actors(torch.from_numpy(obs).unsqueeze(1)).squeeze(1).detach().numpy()
    np.testing.assert_array_equal(twin.act(obs), logits.argmax(1))


def test_non_finite_hyperparameters_are_refused():
    for field in ("actor_logit_reg", "lr_actor"):
        with pytest.raises(ConfigError, match="finite"):
            MADDPGConfig(**{field: float("nan")})
