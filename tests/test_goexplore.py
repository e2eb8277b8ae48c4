"""Go-Explore's archive, selection, return and exploration phase, and I-Go-Explore runs."""

import numpy as np
import pytest

from igx_lite.env import GameConfig, TagGame

from igx_lite.errors import ConfigError
from igx_lite.goexplore import Archive, GoExplore, GoExploreConfig, cells_of
from igx_lite.lab.run_folder import train_run
from igx_lite.replay import ReplayBuffer
from igx_lite.rollout import play_episode, random_policy, replay
from conftest import assert_a_killed_run_resumes_exactly, small_run

from igx_lite.train import Trainer


def snap(game):
    return game.snapshot()


def test_cells_are_a_coarse_grid_of_positions_not_exact_floats():
    pos = np.array([[0.01, 0.19], [0.199, -0.01], [-0.2, 1.0]])
    np.testing.assert_array_equal(cells_of(pos, 0.2), [[0, 0], [0, -1], [-1, 5]])


def test_a_new_cell_is_added_and_a_known_one_replaced_only_by_a_shorter_or_better_way():
    game = TagGame()
    game.reset(seed=0)
    archive = Archive(agent=0)
    long_way = np.zeros((10, 4), np.int8)
    assert archive.visit((1, 2), 7, long_way, np.array([5.0, 0, 0, 0]), snap(game), episode=3) is True
    assert archive.visit((1, 2), 8, long_way[:12], np.array([9.0, 0, 0, 0]), snap(game), episode=4) is False
    entry = archive.entries[(1, 2)]
    assert (entry.seed, entry.length, entry.seen, entry.found) == (8, 10, 2, 3)  # same length, higher score wins
    archive.visit((1, 2), 9, long_way[:4], np.array([-1.0, 0, 0, 0]), snap(game), episode=5)
    assert (entry.seed, entry.length, entry.seen) == (9, 4, 3)  # shorter wins, whatever its score
    archive.visit((1, 2), 10, long_way[:6], np.array([99.0, 0, 0, 0]), snap(game), episode=6)
    assert (entry.seed, entry.length, entry.seen) == (9, 4, 4)  # longer never replaces
    assert len(archive) == 1


def test_selection_weights_are_one_over_sqrt_of_times_chosen_plus_one_and_reproducible():
    game = TagGame()
    game.reset(seed=0)
    archive = Archive(agent=0)
    for k in range(3):
        archive.visit((k, 0), 0, np.zeros((1, 4), np.int8), np.zeros(4), snap(game), 0)
    archive.entries[(0, 0)].chosen, archive.entries[(1, 0)].chosen = 3, 8
    cells, p = archive.weights(0.5)
    w = np.array([1 / 2, 1 / 3, 1.0])
    np.testing.assert_allclose(p, w / w.sum())
    picks = lambda seed: [archive.select(np.random.default_rng(seed), 0.5) for _ in range(5)]  # noqa: E731
    chosen_before = {c: e.chosen for c, e in archive.entries.items()}
    first = picks(1)
    for c, e in archive.entries.items():
        e.chosen = chosen_before[c]
    assert picks(1) == first


def test_returning_by_replay_reaches_exactly_the_state_restoring_the_snapshot_gives():
    game = TagGame()
    trace = play_episode(game, random_policy(4, np.random.default_rng(1)), seed=21)
    explorer = GoExplore(GameConfig(), 4, GoExploreConfig(), seed=0)
    game.reset(seed=21)
    snapshots = [None]
    for a in trace.actions:
        game.step(a)
        snapshots.append(game.snapshot())
    explorer.add_trajectory(21, trace.actions.astype(np.int8), trace.positions, np.cumsum(
        np.vstack([np.zeros((1, 4)), trace.rewards]), axis=0), snapshots, episode=0)
    for entry in list(explorer.archives[3].entries.values())[:10]:
        by_restore = explorer.game.restore(entry.snapshot).copy()
        pos_restore, vel_restore = explorer.game.pos.copy(), explorer.game.vel.copy()
        by_replay = replay(explorer.game, entry.seed, entry.actions)
        np.testing.assert_array_equal(by_restore, by_replay)
        np.testing.assert_array_equal(pos_restore, explorer.game.pos)
        np.testing.assert_array_equal(vel_restore, explorer.game.vel)


@pytest.mark.parametrize("return_by", ["restore", "replay"])
def test_each_exploration_phase_adds_exactly_the_configured_number_of_transitions(return_by):
    config = GoExploreConfig(explore_steps=13, return_by=return_by)
    explorer = GoExplore(GameConfig(max_steps=20), 4, config, seed=0)
    game = TagGame(GameConfig(max_steps=20))
    trace = play_episode(game, random_policy(4, np.random.default_rng(0)), seed=5)
    game.reset(seed=5)
    snapshots = [None] + [game.step(a) and game.snapshot() for a in trace.actions]
    returns = np.vstack([np.zeros((1, 4)), np.cumsum(trace.rewards, axis=0)])
    explorer.add_trajectory(5, trace.actions.astype(np.int8), trace.positions, returns, snapshots, episode=0)
    buffer = ReplayBuffer(1000, 4, 16)
    for phase in range(6):
        before = len(buffer)
        info = explorer.explore(buffer, episode=phase)
        assert len(buffer) - before == 13 == info["steps"]
    assert explorer.phases == 6
    # Cells found while exploring carry the whole way from the reset: cell's trajectory + the phase's steps.
    longest = max(e.length for a in explorer.archives for e in a.entries.values())
    assert longest > 20


def test_round_robin_lets_every_agents_archive_drive_in_turn():
    explorer = GoExplore(GameConfig(), 4, GoExploreConfig(), seed=0)
    drivers = []
    for _ in range(8):
        drivers.append(explorer.driver())
        explorer.phases += 1
    assert drivers == [0, 1, 2, 3, 0, 1, 2, 3]


@pytest.mark.parametrize("field, value", [("explore_steps", 0), ("cell_size", 0.0), ("driver", "nobody"),
                                          ("return_by", "teleport"), ("repeat_prob", 1.0)])
def test_bad_exploration_settings_raise_a_clear_error(field, value):
    with pytest.raises(ConfigError, match=field):
        GoExploreConfig(**{field: value})


SMALL_IGX = small_run("igx", seed=1, goexplore=GoExploreConfig(explore_steps=10))


def test_an_igx_run_is_deterministic_grows_archives_and_resumes_exactly_with_them(tmp_path, monkeypatch):
    whole = train_run(SMALL_IGX, tmp_path / "whole", progress=False)
    again = train_run(SMALL_IGX, tmp_path / "again", progress=False)
    assert whole["test"] == again["test"] and whole["explore_steps"] == 60
    text = (tmp_path / "whole" / "metrics.csv").read_text()
    assert text.split("\n")[0].count("archive_size_") == 4 and "detachment_agent_0" in text

    assert_a_killed_run_resumes_exactly(SMALL_IGX, tmp_path, monkeypatch)


def test_the_archive_survives_a_checkpoint_round_trip():
    t = Trainer(SMALL_IGX)
    for _ in range(3):
        t.run_episode()
        t.episode += 1
    state = t.explorer.state_dict()
    other = Trainer(SMALL_IGX)
    other.explorer.load_state_dict(state)
    for a, b in zip(t.explorer.archives, other.explorer.archives):
        assert a.entries.keys() == b.entries.keys()
        for cell, e in a.entries.items():
            f = b.entries[cell]
            assert (e.seed, e.length, e.found, e.seen, e.chosen) == (f.seed, f.length, f.found, f.seen, f.chosen)
            np.testing.assert_array_equal(e.actions, f.actions)
            np.testing.assert_array_equal(e.snapshot.pos, f.snapshot.pos)


def test_without_episode_cells_the_archive_still_starts_from_the_reset_states_and_explores():
    config = SMALL_IGX.with_(goexplore=GoExploreConfig(explore_steps=10, archive_from_episodes=False))
    t = Trainer(config)
    for _ in range(3):
        t.run_episode()
        t.episode += 1
    assert t.explore_steps == 30
    assert all(len(a) > 1 for a in t.explorer.archives)


def test_a_training_episode_archives_its_reset_state_reached_by_no_action():
    t = Trainer(SMALL_IGX)
    t.run_episode()
    start = cells_of(t.last_episode["positions"][:1, : t.game.n_agents], SMALL_IGX.goexplore.cell_size)[0]
    for i, archive in enumerate(t.explorer.archives):
        entry = archive.entries[tuple(start[i].tolist())]
        assert entry.length == 0 and entry.actions.shape == (0, t.game.n_agents) and entry.seed == t.last_episode["seed"]


def test_with_driver_predators_the_prey_never_drives_a_phase():
    explorer = GoExplore(GameConfig(), 4, GoExploreConfig(driver="predators"), seed=0)
    drivers = []
    for _ in range(7):
        drivers.append(explorer.driver())
        explorer.phases += 1
    assert drivers == [0, 1, 2, 0, 1, 2, 0]
    with pytest.raises(ConfigError, match="start = 'cells' is not allowed: expected one of archive, episode_end, earlier"):
        GoExploreConfig(start="cells")


def continuation(**changes):
    """A small Go-Explore run whose phases go on from where each episode ended (experiment 5's arm (c))."""
    from igx_lite.goexplore import GoExploreConfig as Config

    goexplore = Config(explore_steps=6, start="episode_end", explore_policy="driver_random", repeat_prob=0.0, **changes)
    return small_run("ge", seed=3, goexplore=goexplore)


def test_a_matched_continuation_starts_each_phase_where_its_episode_ended_and_keeps_no_archive():
    trainer = Trainer(continuation())
    for _ in range(4):
        trainer.run_episode()
        trainer.episode += 1
        episode, phase = trainer.last_episode, trainer.last_episode["phase"]
        np.testing.assert_array_equal(phase["positions"][0], episode["positions"][-1])  # the episode's last frame
        assert phase["steps"] == 6 and phase["agent"] == (trainer.episode - 1) % 4 and phase["cell"] is None
    assert all(len(a) == 0 for a in trainer.explorer.archives)
    assert trainer.explore_steps == 4 * 6 and len(trainer.buffer) == 4 * (20 + 6)  # the same extra transitions


def test_a_matched_continuation_with_the_arena_rule_ends_a_phase_when_its_driver_leaves():
    trainer = Trainer(continuation(arena_only=True, driver="predators"))
    for _ in range(6):
        trainer.run_episode()
        trainer.episode += 1
        phase = trainer.last_episode["phase"]
        inside = np.all(np.abs(phase["positions"][1:, phase["agent"]]) < 1, axis=-1)
        assert phase["agent"] < 3 and (inside.all() or (phase["steps"] == len(inside) and not inside[-1]))
        assert inside[:-1].all()


def test_a_killed_matched_continuation_resumes_exactly(tmp_path, monkeypatch):
    config = continuation()
    train_run(config, tmp_path / "whole", progress=False)
    assert_a_killed_run_resumes_exactly(config, tmp_path, monkeypatch, die_at=2)


def filled(start: str, **changes):
    """A small run whose phases spend exactly 6 steps after every episode (experiment 6's rule)."""
    from igx_lite.goexplore import GoExploreConfig as Config

    goexplore = Config(explore_steps=6, start=start, fill=True, explore_policy="driver_random", repeat_prob=0.0,
                       arena_only=True, **changes)
    return small_run("ge", seed=3, goexplore=goexplore)


@pytest.mark.parametrize("start", ["archive", "episode_end", "earlier"])
def test_with_fill_every_episode_adds_exactly_its_steps_in_phases_that_each_keep_the_arena_rule(start):
    trainer = Trainer(filled(start))
    followed = 0
    for _ in range(30):
        trainer.run_episode()
        trainer.episode += 1
        phase = trainer.last_episode["phase"]
        assert phase["steps"] == 6 and len(phase["rewards"]) == 6 and len(phase["positions"]) == 7
        followed += phase.get("phases", 1) > 1
        starts = list(phase.get("starts", [0])) + [6]
        assert all(end > first for first, end in zip(starts, starts[1:])), "every phase takes at least one step"
    assert trainer.explore_steps == 30 * 6 and trainer.env_steps + trainer.explore_steps == 30 * (20 + 6)
    assert followed > 0, "some phase must end early here for the rule to be tested"
    assert trainer.explorer.phases > 30


def test_an_earlier_start_is_a_state_of_the_same_episode_before_its_end():
    trainer = Trainer(filled("earlier", driver="predators"))
    for _ in range(6):
        trainer.run_episode()
        trainer.episode += 1
        episode, phase = trainer.last_episode, trainer.last_episode["phase"]
        earlier = episode["positions"][:-1]  # frames 0..T-1
        hit = [k for k, frame in enumerate(earlier) if np.array_equal(frame, phase["positions"][0])]
        assert hit, "the phase must start at one of the episode's frames before its end"
    assert all(len(a) == 0 for a in trainer.explorer.archives)
    with pytest.raises(ValueError, match='start="earlier" needs the episode\'s frames'):
        trainer.explorer.explore(trainer.buffer, 0, end=None, frames=None)


def test_a_killed_run_with_filled_earlier_phases_resumes_exactly(tmp_path, monkeypatch):
    config = filled("earlier")
    train_run(config, tmp_path / "whole", progress=False)
    assert_a_killed_run_resumes_exactly(config, tmp_path, monkeypatch, die_at=2)
