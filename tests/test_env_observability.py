"""What each agent sees: entities beyond the view radius read zero; own state always seen."""

import numpy as np
import pytest

from igx_lite.env import GameConfig, TagGame

from igx_lite.errors import ConfigError
from igx_lite.rollout import play_episode, random_policy


def columns_of(game, i):
    """For agent i, the entity each pair of observation columns describes (None: itself), in mpe2's order."""
    A, E, P = game.n_agents, game.n_entities, game.n_predators
    cols = [None, None]  # own velocity, own position
    cols += list(range(A, E))  # landmarks' relative positions
    cols += [k for k in range(A) if k != i]  # other agents' relative positions
    cols += [k for k in range(P, A) if k != i]  # other prey's velocities
    return cols


@pytest.mark.parametrize("radius", [0.5, 0.3, 1.2])
def test_entities_farther_than_the_view_radius_are_zeroed_and_nearer_ones_kept(radius):
    masked = TagGame(GameConfig(view_radius=radius))
    full = TagGame(GameConfig(view_radius=None))
    hidden_seen = visible_seen = 0
    for seed in range(20):
        masked.reset(seed=seed)
        full.reset(seed=seed)
        for t in range(30):
            obs, full_obs = masked.observe(), full.observe()
            for i in range(masked.n_agents):
                for slot, j in enumerate(columns_of(masked, i)):
                    got, truth = obs[i, 2 * slot : 2 * slot + 2], full_obs[i, 2 * slot : 2 * slot + 2]
                    if j is not None and np.linalg.norm(masked.pos[j] - masked.pos[i]) > radius:
                        assert np.all(got == 0), f"agent {i} sees entity {j} beyond radius {radius}"
                        hidden_seen += 1
                    else:
                        np.testing.assert_array_equal(got, truth)
                        visible_seen += j is not None
            actions = np.random.default_rng(seed * 100 + t).integers(0, 5, 4)
            masked.step(actions)
            full.step(actions)
    assert hidden_seen > 0 and visible_seen > 0, "the check must meet both cases"


def test_masking_changes_only_observations_not_the_game():
    masked, full = TagGame(GameConfig()), TagGame(GameConfig(view_radius="none"))
    policy = random_policy(4, np.random.default_rng(0))
    a = play_episode(masked, policy, seed=3)
    policy = random_policy(4, np.random.default_rng(0))
    b = play_episode(full, policy, seed=3)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.rewards, b.rewards)


def test_visibility_bits_match_the_distances_and_leave_the_layout_alone():
    game = TagGame()
    game.reset(seed=11)
    seen = game.visibility()
    dist = np.linalg.norm(game.pos[None, :, :] - game.pos[: game.n_agents, None, :], axis=-1)
    np.testing.assert_array_equal(seen, dist <= 0.5)
    assert seen[np.arange(4), np.arange(4)].all(), "an agent always sees itself"
    assert game.observe().shape == (4, 16) and game.obs_dims == (16, 16, 16, 14)


def test_full_observability_sees_everything():
    game = TagGame(GameConfig(view_radius=None))
    game.reset(seed=0)
    assert game.visibility().all()


def test_joint_view_concatenates_masked_observations_and_global_state_is_unmasked():
    game, full = TagGame(), TagGame(GameConfig(view_radius=None))
    for seed in range(10):
        obs = game.reset(seed=seed)
        full.reset(seed=seed)
        joint = game.joint_view()
        assert joint.shape == (62,) and joint.dtype == np.float32
        np.testing.assert_array_equal(joint[:16], obs[0, :16])
        np.testing.assert_array_equal(joint[48:], obs[3, :14])
        np.testing.assert_array_equal(game.global_state(), full.joint_view())
    batch = np.stack([game.observe()] * 7)  # (7, A, D): a batch of joint observations
    assert game.joint_view(batch).shape == (7, 62)


@pytest.mark.parametrize(
    "field, value, allowed",
    [
        ("n_predators", 0, ">= 1"),
        ("n_prey", 1.5, "integer"),
        ("n_landmarks", -1, ">= 0"),
        ("max_steps", True, "integer"),
        ("view_radius", -0.5, "positive"),
        ("view_radius", float("nan"), "positive"),
        ("view_radius", "far", "none"),
    ],
)
def test_a_bad_config_value_raises_one_error_naming_field_value_and_what_is_allowed(field, value, allowed):
    with pytest.raises(ConfigError) as err:
        GameConfig(**{field: value})
    message = str(err.value)
    assert field in message and repr(value) in message and allowed in message


def test_view_radius_none_spelled_as_text_means_full_observability():
    assert GameConfig(view_radius="None").view_radius is None
    assert GameConfig(view_radius=1).view_radius == 1.0


def test_bad_actions_raise_a_clear_error():
    game = TagGame()
    game.reset(seed=0)
    for bad in ([0, 1, 2], [0, 1, 2, 5], [0.5, 1, 2, 3], "up"):
        with pytest.raises(ValueError, match="actions must be 4 integers in 0..4"):
            game.step(bad)
