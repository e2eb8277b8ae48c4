"""The game is mpe2's simple_tag_v3, step for step (positions, velocities, rewards, observations)."""

import numpy as np
import pytest
from conftest import mpe2_world_arrays

from igx_lite.env import GameConfig, TagGame

TOL = 1e-8


def run_side_by_side(make_mpe2, counts, steps, seeds):
    """Drive both games with the same random joint actions; return the largest differences."""
    n_pred, n_prey, n_land = counts
    game = TagGame(GameConfig(n_predators=n_pred, n_prey=n_prey, n_landmarks=n_land, max_steps=steps, view_radius=None))
    ref = make_mpe2(num_adversaries=n_pred, num_good=n_prey, num_obstacles=n_land, max_cycles=steps)
    names = game.agent_names
    assert list(ref.possible_agents) == list(names)
    worst = dict(pos=0.0, vel=0.0, reward=0.0, obs=0.0, state=0.0)
    compared = 0
    for seed in seeds:
        obs = game.reset(seed=seed)
        ref_obs, _ = ref.reset(seed=seed)
        rng = np.random.default_rng(1000 + seed)
        for t in range(steps + 1):
            pos, vel = mpe2_world_arrays(ref)
            worst["pos"] = max(worst["pos"], np.abs(pos - game.pos).max())
            worst["vel"] = max(worst["vel"], np.abs(vel - game.vel).max())
            for i, name in enumerate(names):
                assert ref_obs[name].shape == (game.obs_dims[i],)
                worst["obs"] = max(worst["obs"], np.abs(ref_obs[name] - obs[i, : game.obs_dims[i]]).max())
            worst["state"] = max(worst["state"], np.abs(ref.state() - game.global_state()).max())
            if t == steps:
                break
            actions = rng.integers(0, 5, game.n_agents)
            obs, rewards, done = game.step(actions)
            ref_obs, ref_rewards, _, ref_trunc, _ = ref.step({n: int(a) for n, a in zip(names, actions)})
            worst["reward"] = max(worst["reward"], max(abs(ref_rewards[n] - r) for n, r in zip(names, rewards)))
            assert done == all(ref_trunc.values())
            compared += 1
    return worst, compared


def test_game_matches_mpe2_for_1000_random_joint_steps_over_several_seeds(make_mpe2):
    worst, compared = run_side_by_side(make_mpe2, (3, 1, 2), steps=250, seeds=[0, 1, 2, 3, 7])
    assert compared >= 1000
    for what, diff in worst.items():
        assert diff <= TOL, f"{what} differs from mpe2 by {diff}"


@pytest.mark.parametrize("counts", [(5, 2, 3), (1, 3, 0)])
def test_game_matches_mpe2_with_other_counts_of_predators_prey_and_landmarks(make_mpe2, counts):
    worst, _ = run_side_by_side(make_mpe2, counts, steps=100, seeds=[4, 5])
    for what, diff in worst.items():
        assert diff <= TOL, f"{what} differs from mpe2 by {diff} with counts {counts}"


def test_reset_with_a_seed_gives_mpe2s_initial_world(make_mpe2):
    game, ref = TagGame(), make_mpe2()
    for seed in [0, 42, 123456]:
        game.reset(seed=seed)
        ref.reset(seed=seed)
        pos, vel = mpe2_world_arrays(ref)
        np.testing.assert_array_equal(game.pos, pos)
        np.testing.assert_array_equal(game.vel, vel)
    # Without a seed both continue their own generator: the next world differs.
    first = game.pos.copy()
    game.reset()
    assert not np.array_equal(first, game.pos)


def test_contacts_push_agents_apart_as_in_mpe2(make_mpe2):
    """A seed-independent check of the collision force: two agents placed overlapping."""
    game, ref = TagGame(GameConfig(view_radius=None)), make_mpe2()
    game.reset(seed=0)
    ref.reset(seed=0)
    world = ref.unwrapped.world
    overlap = {0: [0.0, 0.0], 1: [0.05, 0.0], 3: [0.0, 0.06]}  # predators 0, 1 and the prey touch
    for i, p in overlap.items():
        game.pos[i] = p
        world.agents[i].state.p_pos = np.array(p, dtype=float)
    game._update_geometry()
    obs, rewards, _ = game.step(np.zeros(4, dtype=int))
    _, ref_rewards, _, _, _ = ref.step({n: 0 for n in game.agent_names})
    pos, vel = mpe2_world_arrays(ref)
    np.testing.assert_allclose(game.pos, pos, atol=TOL, rtol=0)
    np.testing.assert_allclose(game.vel, vel, atol=TOL, rtol=0)
    assert np.abs(game.vel[:2]).max() > 0.1, "overlapping agents should be pushed apart"
    assert rewards[0] == ref_rewards["adversary_0"] > 0, "a predator touching the prey is rewarded"
