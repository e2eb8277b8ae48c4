"""Snapshot and restore: exact, cheap, and the same place a replay of the actions reaches."""

import copy

import numpy as np
import pytest

from igx_lite.env import GameConfig, TagGame
from igx_lite.rollout import play_episode, random_policy, replay


def test_restoring_a_snapshot_gives_bit_for_bit_the_same_future():
    game = TagGame()
    game.reset(seed=5)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, (60, 4))
    for a in actions[:20]:
        game.step(a)
    snap = game.snapshot()
    future = [game.step(a) for a in actions[20:]]
    game.restore(snap)
    again = [game.step(a) for a in actions[20:]]
    for (o1, r1, d1), (o2, r2, d2) in zip(future, again):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        assert d1 == d2


def test_a_snapshot_is_a_copy_that_later_steps_do_not_change():
    game = TagGame()
    game.reset(seed=1)
    snap = game.snapshot()
    kept = copy.deepcopy(snap)
    for _ in range(5):
        game.step(np.array([1, 2, 3, 4]))
    np.testing.assert_array_equal(snap.pos, kept.pos)
    np.testing.assert_array_equal(snap.vel, kept.vel)
    assert snap.t == kept.t == 0


def test_replaying_the_recorded_actions_from_the_reset_seed_reaches_exactly_the_snapshot():
    game = TagGame()
    trace = play_episode(game, random_policy(4, np.random.default_rng(3)), seed=17)
    for t in [1, 37, 100]:
        other = TagGame()
        replay(other, 17, trace.actions[:t])
        np.testing.assert_array_equal(other.pos, trace.positions[t])
        game.reset(seed=17)
        for a in trace.actions[:t]:
            game.step(a)
        snap = game.snapshot()
        np.testing.assert_array_equal(other.snapshot().pos, snap.pos)
        np.testing.assert_array_equal(other.snapshot().vel, snap.vel)
        assert other.t == snap.t == t


def test_restore_brings_back_the_reset_generator_too():
    """The next unseeded reset after a restore draws the same world as it did the first time."""
    game = TagGame()
    game.reset(seed=2)
    snap = game.snapshot()
    game.reset()
    first = game.pos.copy()
    game.restore(snap)
    game.reset()
    np.testing.assert_array_equal(game.pos, first)


def test_a_finished_episode_cannot_step_but_a_restored_one_can():
    game = TagGame(GameConfig(max_steps=3))
    game.reset(seed=0)
    snap = game.snapshot()
    for _ in range(3):
        *_, done = game.step(np.zeros(4, dtype=int))
    assert done
    with pytest.raises(RuntimeError, match="episode is over"):
        game.step(np.zeros(4, dtype=int))
    game.restore(snap)
    game.step(np.zeros(4, dtype=int))


def test_a_snapshot_from_another_game_shape_is_refused():
    small, big = TagGame(), TagGame(GameConfig(n_predators=4))
    small.reset(seed=0)
    with pytest.raises(ValueError, match="entities"):
        big.restore(small.snapshot())
