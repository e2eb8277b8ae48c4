"""The seed-batched engine (igx_lite.lab.batched) against the reference trainer: each seed's results, bit for bit."""

import numpy as np
import pytest
import torch
from conftest import small_run

from igx_lite.env import GameConfig, TagGame

from igx_lite.errors import ConfigError
from igx_lite.experiments.paper import LIVE_GOEXPLORE, LIVE_ICM
from igx_lite.goexplore import GoExploreConfig
from igx_lite.icm import ICMConfig
from igx_lite.lab.batched import BatchTrainer, check_batch
from igx_lite.lab.batched_game import BatchedTagGame
from igx_lite.train import Trainer

PREY_MODEL = "data/default/long_maddpg/seed_0/model.pt"
SEEDS = (4, 7, 9)


def assert_same_state(a, b, where=""):
    """Two state_dicts (nested dicts, lists, tensors, arrays, numbers) are equal, bit for bit."""
    if isinstance(a, torch.Tensor):
        assert torch.equal(a, b), f"{where} differs: largest difference {(a.double() - b.double()).abs().max().item():g}"
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), f"{where} differs"
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            assert_same_state(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), f"{where}: lengths {len(a)} != {len(b)}"
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same_state(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def without_seconds(rows):
    return [{k: v for k, v in row.items() if k != "seconds"} for row in rows]


def check_equal(config, seeds=SEEDS, stacked_updates=True):
    configs = [config.with_(seed=s) for s in seeds]
    references = []
    for c in configs:
        t = Trainer(c)
        t.train(progress=False)
        references.append(t)
    batch = BatchTrainer.start(configs, stacked_updates=stacked_updates)
    batch.train(progress=False)
    tests = batch.test()
    for ref, got, test in zip(references, batch.trainers, tests):
        where = f"seed {ref.config.seed}"
        assert (got.episode, got.env_steps, got.explore_steps, got.updates) == \
            (ref.episode, ref.env_steps, ref.explore_steps, ref.updates), where
        assert_same_state(without_seconds(ref.metrics), without_seconds(got.metrics), f"{where} metrics")
        assert_same_state(ref.test(), test, f"{where} test")
        state_ref, state = ref.state_dict(), got.state_dict()
        for part in ("counters", "metrics"):
            state_ref.pop(part), state.pop(part)
        assert_same_state(state_ref, state, f"{where} state")
    return references, batch


@pytest.mark.parametrize("stacked_updates", [True, False], ids=["stacked updates", "updates seed by seed"])
@pytest.mark.parametrize("method", ["maddpg", "icm", "ge", "igx"])
def test_every_method_equals_single_runs(method, stacked_updates):
    config = small_run(method, goexplore=GoExploreConfig(explore_steps=10))
    references, _ = check_equal(config, stacked_updates=stacked_updates)
    assert all(t.updates > 0 for t in references), "the runs must learn for the comparison to mean anything"


def test_live_settings_and_seeds_that_reach_the_warm_up_apart():
    """Live exploration (phases that end when their driver leaves the arena, the policies acting in them,
    normalised curiosity): the seeds' buffers fill apart, so some seeds learn before others."""
    config = small_run("igx", icm=ICMConfig(**LIVE_ICM), goexplore=GoExploreConfig(explore_steps=10, **LIVE_GOEXPLORE),
                       maddpg={"warmup": 70})
    references, _ = check_equal(config)
    assert len({t.explore_steps for t in references}) > 1, "the seeds' phases must differ in length here"


def test_phases_that_replay_their_cells_with_the_policies_and_a_random_driver():
    check_equal(small_run("igx", goexplore=GoExploreConfig(explore_steps=10, return_by="replay", explore_policy="policy",
                                                           driver="random")))


def test_continuation_and_predator_drivers():
    config = small_run("ge", goexplore=GoExploreConfig(explore_steps=10, start="episode_end", **LIVE_GOEXPLORE))
    check_equal(config)
    check_equal(small_run("ge", goexplore=GoExploreConfig(explore_steps=10, driver="predators", **LIVE_GOEXPLORE)))


@pytest.mark.parametrize("prey", ["evader", "frozen"])
def test_fixed_prey(prey):
    config = small_run("maddpg", prey=prey, prey_model=PREY_MODEL if prey == "frozen" else None,
                       test_view_radius=None).with_(game=GameConfig(max_steps=100))
    check_equal(config, seeds=(0, 1))


def test_per_step_regime_and_one_seed():
    check_equal(small_run("icm", maddpg={"update_every": 1}), seeds=(5,))


def test_batched_game_equals_reference_games():
    config = GameConfig(n_predators=2, n_prey=2, n_landmarks=1, max_steps=200)  # long: prey cross the border
    games, batch = [TagGame(config) for _ in range(5)], BatchedTagGame(config, 5)
    seeds = [11, 12, 13, 14, 15]
    assert np.array_equal(batch.reset(seeds), np.stack([g.reset(seed=s) for g, s in zip(games, seeds)]))
    rng = np.random.default_rng(0)
    done, beyond = False, 0
    while not done:
        a = np.full((5, 4), rng.integers(0, 5))  # the same move for a while: agents travel far
        steps = [g.step(a[k]) for k, g in enumerate(games)]
        obs, rewards, done = batch.step(a)
        assert np.array_equal(obs, np.stack([s[0] for s in steps]))
        assert np.array_equal(rewards, np.stack([s[1] for s in steps]))
        beyond += int((np.abs(batch.pos[:, 2:4]) >= 1).any())
    assert beyond > 0, "some prey must leave the arena, where the penalty's exp applies"


def test_a_batch_is_one_configuration():
    with pytest.raises(ConfigError, match="different configurations"):
        check_batch([small_run("maddpg", seed=0), small_run("icm", seed=1)])
    with pytest.raises(ConfigError, match="each seed once"):
        check_batch([small_run("maddpg", seed=0), small_run("maddpg", seed=0)])


def test_batch_folders_equal_single_run_folders_and_resume_after_a_crash(tmp_path, monkeypatch):
    from igx_lite.lab import batched
    from igx_lite.lab.recheck import compare_runs, reproduced
    from igx_lite.lab.run_folder import CHECKPOINT, train_batch, train_run

    configs = [small_run("igx", seed=s, goexplore=GoExploreConfig(explore_steps=10)) for s in (1, 2)]
    for c in configs:
        train_run(c, tmp_path / "single" / f"seed_{c.seed}", progress=False)
    outs = [tmp_path / "batch" / f"seed_{c.seed}" for c in configs]
    original = batched.BatchTrainer.run_episode

    def dies_in_episode_4(self):
        if self.episode == 3:
            raise KeyboardInterrupt("killed")
        return original(self)

    monkeypatch.setattr(batched.BatchTrainer, "run_episode", dies_in_episode_4)
    with pytest.raises(KeyboardInterrupt):
        train_batch(configs, outs, progress=False)
    assert all((o / CHECKPOINT).exists() for o in outs), "each seed keeps its own checkpoint"
    monkeypatch.setattr(batched.BatchTrainer, "run_episode", original)
    summaries = train_batch(configs, outs, progress=False)
    assert [s["resumed_at_episode"] for s in summaries] == [2, 2]
    assert [s["provenance"]["batch_seeds"] for s in summaries] == [[1, 2], [1, 2]]
    for c, o in zip(configs, outs):
        result = compare_runs(tmp_path / "single" / f"seed_{c.seed}", o)
        assert reproduced(result), result
        assert not (o / CHECKPOINT).exists()


def test_sweeps_group_runs_of_one_configuration(tmp_path):
    from igx_lite.lab.sweep import RunSpec, batches

    specs = [RunSpec(small_run(m, seed=s), tmp_path / f"{m}_{s}") for s in range(5) for m in ("maddpg", "icm")]
    groups = batches(specs, 2)
    assert [[(g.config.method, g.config.seed) for g in b] for b in groups] == [
        [("maddpg", 0), ("maddpg", 1)], [("icm", 0), ("icm", 1)], [("maddpg", 2), ("maddpg", 3)],
        [("icm", 2), ("icm", 3)], [("maddpg", 4)], [("icm", 4)]]


def test_a_seed_twice_goes_to_two_batches(tmp_path):
    from igx_lite.lab.sweep import RunSpec, batches

    specs = [RunSpec(small_run("maddpg", seed=s), tmp_path / f"{k}") for k, s in enumerate((0, 1, 0))]
    assert [[g.out.name for g in b] for b in batches(specs, 30)] == [["0", "1"], ["2"]]


def test_batch_seeds_option_says_what_it_takes(capsys):
    from igx_lite.lab.cli import main

    with pytest.raises(SystemExit):
        main(["reproduce", "exp4", "--smoke", "--batch-seeds", "many"])
    assert "expected auto or an integer in 1..1000, got 'many'" in capsys.readouterr().err


def test_auto_batches_spread_the_runs_over_the_workers_at_most_ten_within_memory():
    from igx_lite.experiments.exp4 import ARMS, arm_config
    from igx_lite.lab.memory import LARGEST_BATCH, MEMORY_SHARE, batch_seeds_for, run_memory

    config = arm_config(ARMS[0], 0)
    plenty = 10 ** 15
    assert LARGEST_BATCH == 10
    assert batch_seeds_for(config, 150, 2, memory=plenty) == 10  # experiment 4: 15 batches of 10, not 5 of 30
    assert batch_seeds_for(config, 6, 2, memory=plenty) == 3  # two batches, one per worker
    assert batch_seeds_for(config, 1, 2, memory=plenty) == 1
    per_run = sum(run_memory(config).values())
    assert batch_seeds_for(config, 150, 2, memory=int(2 * 4 * per_run / MEMORY_SHARE) + 1) == 4  # what 2 x 4 runs need


def test_runs_resumed_at_different_episodes_catch_up_and_train_together(tmp_path, monkeypatch):
    """A kill between two seeds' checkpoint saves leaves them at different episodes: the one behind trains
    alone until it reaches the other, then both go on as one batch, and each folder is a single run's."""
    import shutil

    from igx_lite.lab import batched
    from igx_lite.lab.recheck import compare_runs, reproduced
    from igx_lite.lab.run_folder import CHECKPOINT, train_batch, train_run

    configs = [small_run("icm", seed=s) for s in (1, 2)]
    for c in configs:
        train_run(c, tmp_path / "single" / f"seed_{c.seed}", progress=False)
    outs = [tmp_path / "batch" / f"seed_{c.seed}" for c in configs]
    original = batched.BatchTrainer.run_episode
    seen = []

    def dies_at(episode):
        def run_episode(self):
            if self.episode == episode:
                raise KeyboardInterrupt("killed")
            seen.append((self.episode, [t.config.seed for t in self.trainers]))
            return original(self)
        return run_episode

    monkeypatch.setattr(batched.BatchTrainer, "run_episode", dies_at(3))
    with pytest.raises(KeyboardInterrupt):
        train_batch(configs, outs, progress=False)
    shutil.copy(outs[0] / CHECKPOINT, tmp_path / "seed_1_at_2.pt")  # seed 1 as it stood at episode 2
    monkeypatch.setattr(batched.BatchTrainer, "run_episode", dies_at(5))
    with pytest.raises(KeyboardInterrupt):
        train_batch(configs, outs, progress=False)
    shutil.copy(tmp_path / "seed_1_at_2.pt", outs[0] / CHECKPOINT)  # seed 1 at 2, seed 2 at 4
    monkeypatch.setattr(batched.BatchTrainer, "run_episode", dies_at(None))
    seen.clear()
    summaries = train_batch(configs, outs, progress=False)
    assert seen == [(2, [1]), (3, [1]), (4, [1, 2]), (5, [1, 2])], seen
    assert [s["resumed_at_episode"] for s in summaries] == [2, 4]
    for c, o in zip(configs, outs):
        result = compare_runs(tmp_path / "single" / f"seed_{c.seed}", o)
        assert reproduced(result), result


@pytest.mark.parametrize("start", ["archive", "episode_end", "earlier"])
def test_phases_that_fill_their_steps_from_every_kind_of_start(start):
    """Experiment 6's phases: every seed spends exactly explore_steps per episode, in as many phases as it takes;
    the seeds begin their next phases at different steps of the lockstep."""
    config = small_run("ge", goexplore=GoExploreConfig(explore_steps=10, start=start, fill=True, **LIVE_GOEXPLORE))
    references, batch = check_equal(config)
    assert all(t.explore_steps == 10 * t.episode for t in batch.trainers)
    assert any(t.explorer.phases > t.episode for t in references), "some phase must end early and be followed"
