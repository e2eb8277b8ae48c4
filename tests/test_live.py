"""The live exploration settings, the exploration diagnostics and the test settings (notebooks 02-04)."""

import json

import numpy as np
import pytest
import torch

from igx_lite.diagnostics import ExplorationStats, intrinsic_ratio
from igx_lite.env import GameConfig, TagGame
from igx_lite.errors import ConfigError
from igx_lite.experiments.paper import LIVE_GOEXPLORE, LIVE_ICM, group_config, group_regime
from igx_lite.goexplore import GoExplore, GoExploreConfig, inside_arena
from igx_lite.icm import ICM, ICMConfig
from igx_lite.lab.run_folder import TEST_SETTINGS, evaluate_settings, train_run
from igx_lite.replay import ReplayBuffer
from igx_lite.train import Trainer
from igx_lite.train_config import TEST_SEED
from conftest import assert_a_killed_run_resumes_exactly, small_run
from test_icm import OBS_DIMS, game_transitions

NAMES = ["adversary_0", "adversary_1", "adversary_2", "agent_0"]


# -- exploration diagnostics ---------------------------------------------------------------
def test_exploration_stats_count_inside_the_arena_and_contacts_by_source_per_interval():
    stats = ExplorationStats(4)
    pos = np.zeros((3, 4, 2))
    pos[0, 1] = [1.2, 0.0]  # adversary_1 outside once
    pos[2, 3] = [0.0, -1.0]  # the prey on the border: outside (|y| < 1 is inside)
    rewards = np.zeros((3, 4))
    rewards[1, :3], rewards[1, 3] = 20.0, -20.0  # two contacts on one step
    stats.add("episode", pos, rewards)
    row = stats.interval_row(NAMES)
    assert row["transitions_episode"] == 3
    assert row["inside_episode_adversary_0"] == 1.0 and row["inside_episode_adversary_1"] == pytest.approx(2 / 3)
    assert row["inside_episode_agent_0"] == pytest.approx(2 / 3)
    assert row["contacts_per_1000_episode"] == pytest.approx(1000 * 2 / 3)
    stats.add("explore", pos[:1], rewards[:1])
    row = stats.interval_row(NAMES)  # the interval since the last row only
    assert row["transitions_episode"] == 0 and np.isnan(row["inside_episode_adversary_0"])
    assert row["transitions_explore"] == 1 and row["contacts_per_1000_explore"] == 0.0
    whole = stats.summary(NAMES)
    assert whole["episode"]["transitions"] == 3 and whole["explore"]["inside"]["adversary_1"] == 0.0


def test_the_intrinsic_ratio_is_the_ratio_of_mean_magnitudes_and_none_without_extrinsic_reward():
    rows = [{f"intrinsic_reward_{n}": v, f"extrinsic_magnitude_{n}": e}
            for v, e in ((float("nan"), float("nan")), (1.0, 4.0), (3.0, 4.0)) for n in NAMES[:1]]
    assert intrinsic_ratio(rows, NAMES[:1]) == {"adversary_0": 0.5}
    assert intrinsic_ratio(rows, NAMES[:1], last=0.5) == {"adversary_0": 0.75}
    assert intrinsic_ratio([{"intrinsic_reward_x": 1.0, "extrinsic_magnitude_x": 0.0}], ["x"]) == {"x": None}
    assert intrinsic_ratio([{"critic_loss_x": 1.0}], ["x"]) == {"x": None}  # no curiosity at all


def test_a_run_counts_every_stored_transition_by_its_source_and_resumes_with_the_counts(tmp_path, monkeypatch):
    config = small_run("igx", seed=2, goexplore=GoExploreConfig(explore_steps=7))
    summary = train_run(config, tmp_path / "whole", progress=False)
    e = summary["exploration"]
    assert e["episode"]["transitions"] == summary["env_steps"] == 120
    assert e["explore"]["transitions"] == summary["explore_steps"] == 42
    assert all(0 <= v <= 1 for source in ("episode", "explore") for v in e[source]["inside"].values())
    assert set(e["intrinsic_ratio"]) == set(NAMES)
    header = (tmp_path / "whole" / "metrics.csv").read_text().split("\n")[0]
    assert "inside_explore_agent_0" in header and "contacts_per_1000_episode" in header
    assert_a_killed_run_resumes_exactly(config, tmp_path, monkeypatch)


# -- live curiosity: normalised by a running std -----------------------------------------------
def test_normalised_curiosity_divides_by_the_std_of_every_error_seen_in_training_only():
    obs, actions, next_obs = game_transitions(episodes=4)
    icm = ICM(OBS_DIMS, 5, ICMConfig(normalise=True, eta=0.5), seed=0)
    raw = ICM(OBS_DIMS, 5, ICMConfig(eta=1.0), seed=0)  # the same weights, the raw error
    errors = []
    for k in range(3):
        b = slice(64 * k, 64 * (k + 1))
        errors.append(raw.intrinsic_reward(obs[b], actions[b], next_obs[b]))  # (B, A), before learning
        reward, _ = icm.step(obs[b], actions[b], next_obs[b])
        raw.step(obs[b], actions[b], next_obs[b])
        std = torch.cat(errors).double().std(dim=0, unbiased=False)  # every error so far, per agent
        torch.testing.assert_close(reward, (0.5 * errors[-1] / std).float(), rtol=1e-4, atol=1e-6)
    before = icm.error_stats.count
    icm.intrinsic_reward(obs[:64], actions[:64], next_obs[:64])  # a view: the statistics stay
    assert icm.error_stats.count == before
    again = ICM(OBS_DIMS, 5, ICMConfig(normalise=True, eta=0.5), seed=0)
    again.load_state_dict(icm.state_dict())
    np.testing.assert_array_equal(again.error_stats.var, icm.error_stats.var)
    assert again.error_stats.count == icm.error_stats.count


# -- live Go-Explore: inside the arena, a random driver among policies ---------------------------
class Constant:
    """A stand-in learner whose every agent always plays action 3."""

    def act(self, obs, rng=None):
        return np.full(4, 3)


def test_arena_only_archives_hold_only_arena_cells_and_a_phase_ends_when_its_driver_leaves():
    config = GoExploreConfig(explore_steps=200, arena_only=True, repeat_prob=0.9)
    explorer = GoExplore(GameConfig(), 4, config, seed=0)
    game = TagGame(GameConfig())
    game.reset(seed=3)
    explorer.add_start(3, game.pos.copy(), episode=0)
    buffer = ReplayBuffer(10_000, 4, 16)
    ended_early = 0
    for k in range(12):
        info = explorer.explore(buffer, episode=k)
        driver_end = info["positions"][-1, info["agent"]]
        if info["steps"] < 200:
            ended_early += 1
            assert not inside_arena(driver_end)  # it stopped right after leaving
            assert inside_arena(info["positions"][1:-1, info["agent"]]).all()
    assert ended_early > 0  # repeated actions fly off the plane: some phases had to be stopped
    for archive in explorer.archives:
        cells = np.array(list(archive.entries))
        assert (cells >= -5).all() and (cells <= 4).all()  # the 10 x 10 grid of the arena, cell side 0.2


def test_the_driver_explores_at_random_while_the_others_follow_their_policies():
    explorer = GoExplore(GameConfig(), 4, GoExploreConfig(explore_policy="driver_random"), seed=0)
    actions = np.array([explorer.explore_actions(None, np.zeros(4, int), Constant(), driver=1) for _ in range(200)])
    assert (actions[:, [0, 2, 3]] == 3).all()
    assert len(set(actions[:, 1].tolist())) == 5  # every action, at random


def test_the_live_preset_switches_curiosity_and_exploration_and_shares_the_maddpg_runs():
    live = group_config("long_igx50", 0, "live")
    assert live.icm == ICMConfig(**LIVE_ICM) and live.goexplore == GoExploreConfig(explore_steps=50, **LIVE_GOEXPLORE)
    assert live.maddpg == group_config("long_igx50", 0).maddpg
    assert group_config("long_maddpg", 0, "live") == group_config("long_maddpg", 0)
    assert group_regime("long_maddpg", "live") == "default" and group_regime("long_icm", "live") == "live"
    assert group_regime("long_maddpg", "per-step-live") == "per-step"
    with pytest.raises(ConfigError, match="preset"):
        group_config("long_icm", 0, "lively")


# -- test settings ------------------------------------------------------------------------
def test_the_test_setting_is_an_option_and_full_observability_plays_a_game_without_a_view_radius(tmp_path):
    config = small_run("maddpg", seed=3)
    t = Trainer(config)
    t.train(progress=False)
    greedy = t.test()
    assert (greedy["view_radius"], greedy["actions"]) == ("train", "greedy")
    full = t.test(view_radius=None, actions="sampled")
    game, rng = TagGame(GameConfig(max_steps=20, view_radius=None)), np.random.default_rng([3, 4])
    by_hand = t.play_greedy(range(TEST_SEED, TEST_SEED + 3), game, rng).mean(axis=0)
    assert full["per_agent"]["agent_0"] == by_hand[3] and full["view_radius"] is None
    configured = Trainer(config.with_(test_view_radius="none", test_actions="sampled"))
    configured.learner.load_state_dict(t.learner.state_dict())
    assert configured.test() == full
    for bad in ({"test_view_radius": -1.0}, {"test_view_radius": "all"}, {"test_actions": "best"}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            config.with_(**bad)


def test_a_finished_run_is_tested_in_every_setting_once(tmp_path):
    train_run(small_run("icm", seed=4), tmp_path / "r", progress=False)
    first = evaluate_settings(tmp_path / "r")
    assert set(first["settings"]) == set(TEST_SETTINGS)
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert first["settings"]["train_view_greedy"] == summary["test"]  # the run's own test, recomputed
    stamp = (tmp_path / "r" / "tests.json").stat().st_mtime_ns
    assert evaluate_settings(tmp_path / "r") == first and (tmp_path / "r" / "tests.json").stat().st_mtime_ns == stamp


def test_the_command_line_takes_the_live_preset_and_the_test_setting(tmp_path):
    from igx_lite.lab.cli import main

    out = tmp_path / "r"
    assert main(["train", "--method", "igx", "--preset", "live", "--episodes", "4", "--steps", "20", "--warmup", "40",
                 "--batch-size", "32", "--hidden", "8", "--eval-every", "2", "--checkpoint-every", "2",
                 "--eval-episodes", "1", "--test-episodes", "2", "--explore-steps", "5", "--eta", "0.2",
                 "--test-view-radius", "none", "--test-actions", "sampled", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["icm"] == {**summary["config"]["icm"], "normalise": True, "eta": 0.2}
    assert summary["config"]["goexplore"]["arena_only"] is True
    assert summary["test"]["view_radius"] is None and summary["test"]["actions"] == "sampled"


# -- the pilot that chose the live curiosity scale ---------------------------------------------
def test_the_pilot_chooses_the_eta_nearest_the_bands_middle_on_a_log_scale():
    from igx_lite.experiments.pilot import choose_eta

    band = (0.1, 1.0)  # middle: 0.316
    assert choose_eta({0.01: [0.01, 0.02], 0.1: [0.1, 0.12], 0.3: [0.3, 0.35], 1.0: [1.1, 0.9]}, band) == 0.3
    assert choose_eta({0.1: [0.12, 0.1], 1.0: [1.1, 0.9]}, band) == 0.1  # 0.11 is nearer than 1.0 on a log scale
    assert choose_eta({0.1: [None, 0.2], 1.0: [None, 2.0]}, band) is None  # a seed without a ratio: no choice


def test_a_smoke_pilot_trains_every_candidate_and_records_its_ratios(tmp_path):
    from igx_lite.experiments.pilot import PILOT_ETAS, PILOT_SEEDS, reproduce_pilot

    record = reproduce_pilot(out=tmp_path, workers=1, smoke=True, progress=False)
    assert set(record["ratios"]) == {str(eta) for eta in PILOT_ETAS}
    assert all(len(r) == len(PILOT_SEEDS) for r in record["ratios"].values())
    assert json.loads((tmp_path / "live_pilot" / "pilot.json").read_text())["smoke"] is True


def test_the_committed_pilot_chose_the_eta_the_live_preset_uses():
    from pathlib import Path

    from igx_lite.experiments.paper import LIVE_ETA

    path = Path(__file__).resolve().parent.parent / "data" / "live_pilot" / "pilot.json"
    if not path.exists():
        pytest.skip("no committed pilot in data/live_pilot yet: python -m igx_lite reproduce pilot")
    record = json.loads(path.read_text())
    assert record["smoke"] is False and record["chosen_eta"] == LIVE_ETA


# -- what a comparison of seeds could have seen ------------------------------------------------
def test_the_smallest_detectable_difference_has_the_asked_power_and_shrinks_with_more_seeds():
    from scipy import stats

    from igx_lite.experiments.statistics import compare_seeds, power_two_sample, smallest_detectable_difference

    d5 = smallest_detectable_difference(1.0, 5, 5)
    assert power_two_sample(d5, 1.0, 5, 5) == pytest.approx(0.8, abs=1e-6)
    assert 1.9 < d5 < 2.1  # the textbook value: about 2 standard deviations at 5 seeds per group
    assert smallest_detectable_difference(1.0, 30, 30) < 0.8 < d5
    assert power_two_sample(0.0, 1.0, 5, 5) == pytest.approx(0.05)  # no effect: the test's own alpha
    rng = np.random.default_rng(0)  # the noncentral t against simulated t-tests
    a, b = rng.normal(d5, 1, (4000, 5)), rng.normal(0, 1, (4000, 5))
    assert np.mean(stats.ttest_ind(a, b, axis=1).pvalue < 0.05) == pytest.approx(0.8, abs=0.03)
    c = compare_seeds([1.0, 2.0, 3.0], [2.0, 4.0, 6.0])
    assert c["difference"] == -2.0 and c["pooled_sd"] == pytest.approx(np.sqrt(2.5)) and 0 < c["p"] < 1
    assert np.isnan(smallest_detectable_difference(0.0, 5, 5))
