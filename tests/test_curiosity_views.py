"""Curiosity maps and ICM recordings: the views a reader looks at."""

import numpy as np
import torch
from rerun.chunk import RrdReader

from igx_lite.env import N_ACTIONS, GameConfig, TagGame
from igx_lite.icm import ICM, ICMConfig
from igx_lite.maddpg import MADDPG, MADDPGConfig
from igx_lite.viz.curiosity_maps import curiosity_map, play_with_curiosity
from igx_lite.viz.recording import write_episodes


def test_a_curiosity_map_is_the_mean_intrinsic_reward_of_one_step_from_each_cell():
    game = TagGame()
    game.reset(seed=1)
    state = game.snapshot()
    icm = ICM(game.obs_dims, N_ACTIONS, ICMConfig(), seed=0)
    m = curiosity_map(game, icm, agent=3, state=state, grid=5)
    assert m.values.shape == (5, 5) and np.all(m.values >= 0)
    np.testing.assert_array_equal(game.pos, state.pos)  # the game is put back
    # One cell by hand: the prey standing at (xs[1], ys[2]), each action once.
    rewards = []
    for a in range(N_ACTIONS):
        pos, vel = state.pos.copy(), state.vel.copy()
        pos[3], vel[3] = (m.xs[1], m.ys[2]), 0.0
        game.restore(type(state)(pos, vel, 0, state.rng))
        o = game.observe()
        o2, _, _ = game.step(np.array([0, 0, 0, a]))
        rewards.append(icm.intrinsic_reward(torch.from_numpy(o[None]), torch.tensor([[0, 0, 0, a]]), torch.from_numpy(o2[None]))[0, 3])
    assert np.isclose(m.values[2, 1], np.mean(rewards), rtol=1e-5)


def test_learning_a_region_darkens_the_map_there():
    game = TagGame()
    game.reset(seed=2)
    state = game.snapshot()
    icm = ICM(game.obs_dims, N_ACTIONS, ICMConfig(lr=3e-3), seed=0)
    before = curiosity_map(game, icm, agent=0, state=state, grid=9)
    # Train on transitions from the left half only (x < 0), as a policy that stays there would.
    obs, actions, next_obs = [], [], []
    rng = np.random.default_rng(0)
    for x in np.linspace(-1.2, -0.1, 12):
        for y in np.linspace(-1.2, 1.2, 12):
            pos = state.pos.copy()
            pos[0] = (x, y)
            a = rng.integers(0, N_ACTIONS, 4)
            obs.append(game.restore(type(state)(pos, state.vel * 0, 0, state.rng)))
            o2, _, _ = game.step(a)
            actions.append(a), next_obs.append(o2)
    batch = [torch.from_numpy(np.array(x)) for x in (obs, actions, next_obs)]
    for _ in range(300):
        icm.step(*batch)
    after = curiosity_map(game, icm, agent=0, state=state, grid=9)
    left, right = before.xs < 0, before.xs > 0.3
    drop_left = after.values[:, left].mean() / before.values[:, left].mean()
    drop_right = after.values[:, right].mean() / before.values[:, right].mean()
    assert drop_left < 0.5 * drop_right, (drop_left, drop_right)


def test_an_icm_recording_carries_intrinsic_next_to_extrinsic_rewards_and_the_map(tmp_path):
    game = TagGame(GameConfig(max_steps=15))
    learner = MADDPG(game.obs_dims, N_ACTIONS, MADDPGConfig(hidden=8), seed=0)
    icm = ICM(game.obs_dims, N_ACTIONS, ICMConfig(hidden=8), seed=0)
    trace = play_with_curiosity(game, learner, icm, seed=3)
    assert trace.extras["intrinsic"].shape == (15, 4) and np.all(trace.extras["intrinsic"] > 0)
    game.reset(seed=3)
    m = curiosity_map(game, icm, agent=0, state=game.snapshot(), grid=4)
    path = write_episodes(tmp_path / "icm.rrd", game.scene(), [trace], layers=[m.layer("adversary_0", 0)])
    rows = {}
    for chunk in RrdReader(path).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    for name in game.agent_names:
        assert rows.get(f"/rewards/{name}/intrinsic", 0) >= 15 and rows.get(f"/rewards/{name}/extrinsic", 0) >= 15
    assert "/world/curiosity/adversary_0" in rows
