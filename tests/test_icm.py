"""The curiosity module: novelty that is learnt stops paying; the inverse model learns the dynamics."""

import numpy as np
import pytest
import torch

from igx_lite.env import N_ACTIONS, GameConfig, TagGame

from igx_lite.errors import ConfigError
from igx_lite.icm import ICM, ICMConfig
from igx_lite.errors import NonFiniteError
from igx_lite.lab.run_folder import train_run
from igx_lite.rollout import random_policy
from conftest import assert_a_killed_run_resumes_exactly, small_run

from igx_lite.train import Trainer

OBS_DIMS = (16, 16, 16, 14)


def game_transitions(episodes=20, seed=0):
    """Random-play transitions of the real game as (obs, actions, next_obs) tensors."""
    game = TagGame(GameConfig(max_steps=50))
    policy = random_policy(4, np.random.default_rng(seed))
    obs, actions, next_obs = [], [], []
    for k in range(episodes):
        o = game.reset(seed=seed * 1000 + k)
        done = False
        while not done:
            a = policy(o)
            o2, _, done = game.step(a)
            obs.append(o), actions.append(a), next_obs.append(o2)
            o = o2
    return torch.from_numpy(np.array(obs)), torch.from_numpy(np.array(actions)), torch.from_numpy(np.array(next_obs))


@pytest.mark.parametrize("target", ["observation", "encoding"])
def test_training_on_one_repeated_transition_makes_its_intrinsic_reward_fall(target):
    icm = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(target=target), seed=0)
    obs, actions, next_obs = (x[:1].repeat(64, *[1] * (x.dim() - 1)) for x in game_transitions(1))
    before = icm.intrinsic_reward(obs, actions, next_obs)[0]
    for _ in range(200):
        icm.step(obs, actions, next_obs)
    after = icm.intrinsic_reward(obs, actions, next_obs)[0]
    assert torch.all(after < 0.1 * before), f"{before} -> {after}"


@pytest.mark.parametrize("target", ["observation", "encoding"])
def test_the_split_first_layers_and_the_loss_are_the_modules_written_plainly(target):
    """predict_next / predict_action skip building [phi, one_hot(a)] and [phi, phi']; step's loss
    is a hand-written cross-entropy. Each must equal the plain formula, gradients included."""
    icm = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(target=target), seed=0)
    obs, actions, next_obs = (x[:256] for x in game_transitions(3))
    phi, phi_next = icm.encode(obs.transpose(0, 1)), icm.encode(next_obs.transpose(0, 1))
    onehot = torch.nn.functional.one_hot(actions.T, N_ACTIONS).float()
    pairs = [
        (icm.predict_next(phi, actions.T), icm.forward_model(torch.cat([phi, onehot], dim=2))),
        (icm.predict_action(phi, phi_next), icm.inverse_model(torch.cat([phi, phi_next], dim=2))),
    ]
    for fast, plain in pairs:
        torch.testing.assert_close(fast, plain, rtol=1e-5, atol=1e-6)
        grads = [torch.autograd.grad(y.pow(2).sum(), icm.params, allow_unused=True, retain_graph=True) for y in (fast, plain)]
        for g_fast, g_plain in zip(*grads):
            if g_plain is not None:
                torch.testing.assert_close(g_fast, g_plain, rtol=1e-4, atol=1e-5)

    logits = icm.predict_action(phi, phi_next)
    expected = torch.nn.functional.cross_entropy(logits.flatten(0, 1), actions.T.flatten(), reduction="none")
    expected = expected.view(4, -1).mean(dim=1).detach().numpy()
    _, stats = icm.step(obs, actions, next_obs)
    np.testing.assert_allclose(stats["icm_inverse_loss"], expected, rtol=1e-5)
    accuracy = (logits.argmax(dim=2) == actions.T).float().mean(dim=1).numpy()
    np.testing.assert_allclose(stats["icm_inverse_accuracy"], accuracy)


def test_the_inverse_model_learns_the_game_above_chance():
    icm = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(), seed=0)
    obs, actions, next_obs = game_transitions(episodes=20)
    rng = np.random.default_rng(0)
    for _ in range(300):
        idx = torch.from_numpy(rng.integers(0, len(obs), 256))
        icm.step(obs[idx], actions[idx], next_obs[idx])
    held_out = game_transitions(episodes=4, seed=1)
    _, stats = ICM.step(icm, *held_out)  # also one more step: accuracy measured before it
    assert np.all(stats["icm_inverse_accuracy"] > 0.5), stats["icm_inverse_accuracy"]  # chance is 0.2


def test_intrinsic_rewards_have_the_batch_shape_are_finite_and_deterministic_by_seed():
    batch = game_transitions(2)
    a = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(), seed=3).intrinsic_reward(*batch)
    b = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(), seed=3).intrinsic_reward(*batch)
    c = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(), seed=4).intrinsic_reward(*batch)
    assert a.shape == (len(batch[0]), 4) and a.dtype == torch.float32
    assert torch.isfinite(a).all() and torch.all(a >= 0)
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_the_prey_padding_is_not_predicted():
    icm = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(), seed=0)
    obs, actions, next_obs = game_transitions(1)
    noisy = next_obs.clone()
    noisy[:, 3, 14:] = 100.0  # garbage in the prey's padding
    assert torch.equal(icm.intrinsic_reward(obs, actions, next_obs), icm.intrinsic_reward(obs, actions, noisy))


def test_a_non_finite_intrinsic_reward_raises_a_clear_error():
    icm = ICM(OBS_DIMS, N_ACTIONS, ICMConfig(), seed=0)
    obs, actions, next_obs = game_transitions(1)
    next_obs[0, 0, 0] = float("nan")
    with pytest.raises(NonFiniteError, match="non-finite intrinsic reward"):
        icm.intrinsic_reward(obs, actions, next_obs)


@pytest.mark.parametrize("field, value", [("target", "pixels"), ("beta", 1.5), ("eta", 0.0), ("reward_clip", -1.0)])
def test_bad_curiosity_settings_raise_a_clear_error(field, value):
    with pytest.raises(ConfigError, match=field):
        ICMConfig(**{field: value})


SMALL_ICM = small_run("icm", seed=2)


def test_an_icm_run_logs_intrinsic_rewards_and_resumes_exactly_with_its_module(tmp_path, monkeypatch):
    train_run(SMALL_ICM, tmp_path / "whole", progress=False)
    rows = (tmp_path / "whole" / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    for name in ("adversary_0", "agent_0"):
        assert f"intrinsic_reward_{name}" in header and f"intrinsic_ratio_{name}" in header
    last = dict(zip(header, rows[-1].split(",")))
    assert float(last["intrinsic_reward_agent_0"]) > 0

    assert_a_killed_run_resumes_exactly(SMALL_ICM, tmp_path, monkeypatch)


def test_the_curiosity_module_changes_what_maddpg_learns():
    """Same seed, same batches: only the intrinsic reward differs, and the actors with it."""
    a, b = Trainer(SMALL_ICM), Trainer(SMALL_ICM.with_(method="maddpg"))
    for t in (a, b):
        for _ in range(4):
            t.run_episode()
            t.episode += 1
    obs = a.game.reset(seed=0)
    assert not np.array_equal(a.learner.actors.numpy_forward(obs), b.learner.actors.numpy_forward(obs))
