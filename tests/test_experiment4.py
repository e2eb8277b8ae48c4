"""Experiment 4 end to end in smoke mode, and its measures."""

import json

import numpy as np
from rerun.chunk import RrdReader

from igx_lite.evader import FrozenPolicy
from igx_lite.experiments.exp4 import (ARMS, BATCHED_SECONDS_PER_RUN, PREY_MODEL, RECORDING, SECONDS_PER_RUN, arm_config,
                                      first_reliable_catch, reproduce_exp4, write_exp4_recordings)
from igx_lite.experiments.exp4_report import REPRODUCTION
from igx_lite.train import Trainer
from igx_lite.train_config import ROOT


def test_every_arm_trains_only_the_predators_against_the_same_frozen_prey():
    configs = {arm.label: arm_config(arm, seed=3) for arm in ARMS}
    assert {c.prey for c in configs.values()} == {"frozen"} and {c.prey_model for c in configs.values()} == {PREY_MODEL}
    assert configs["I-Go-Explore (live)"].goexplore.arena_only and not configs["I-Go-Explore (paper)"].goexplore.arena_only
    assert configs["ICM (live)"].icm.normalise and configs["Go-Explore (live)"].method == "ge"
    t = Trainer(configs["MADDPG"])
    rule = FrozenPolicy(str(ROOT / PREY_MODEL), 3)
    obs = t.game.reset(seed=5)
    for _ in range(10):
        a = t.learner.act(obs, t.act_rng)
        assert a[3] == rule(obs[3:4])[0]  # the prey's action is the frozen policy's, sampling or not
        obs, _, _ = t.game.step(a)


def test_the_first_reliable_catch_is_the_start_of_the_first_good_window_or_the_budget():
    episodes = np.arange(20, 220, 20)
    contacts = np.array([0, 0, 2, 0, 0, 1, 1, 1, 1, 1.5])  # one lucky evaluation is not reliable
    assert first_reliable_catch(episodes, contacts, 200) == 120.0  # evaluations 6-10 average >= 1
    assert first_reliable_catch(episodes, np.zeros(10), 200) == 200.0


def test_the_up_front_estimates_are_the_medians_of_the_committed_runs_times():
    for folder, per_run in (("exp4", SECONDS_PER_RUN), (REPRODUCTION, BATCHED_SECONDS_PER_RUN)):
        seconds = {}
        for arm in ARMS:
            for summary in (ROOT / "data" / folder / arm.folder).glob("seed_*/summary.json"):
                seconds.setdefault(arm.method, []).append(json.loads(summary.read_text())["train_seconds"])
        assert {m: len(s) for m, s in seconds.items()} == {"maddpg": 30, "icm": 30, "ge": 30, "igx": 60}, folder
        assert per_run == {m: 5 * round(np.median(s) / 5) for m, s in seconds.items()}, folder


def test_a_smoke_sweep_of_experiment_4_writes_its_runs_tables_and_verdict(tmp_path, capsys):
    record = reproduce_exp4(out=tmp_path, seeds=2, workers=2, smoke=True, progress=False)
    assert set(record["measures"]) == {arm.label for arm in ARMS}
    assert all(len(m) == 2 for m in record["measures"].values())
    stored = json.loads((tmp_path / "exp4" / "results.json").read_text())
    assert stored["analysis"]["primary"]["a"] == "I-Go-Explore (live)" and len(stored["analysis"]["secondary"]) == 6
    text = (tmp_path / "exp4" / "results.md").read_text()
    assert "primary: I-Go-Explore (live) vs MADDPG" in text and "Holm" in text
    assert "experiment 4: 10 runs" in capsys.readouterr().out  # the up-front estimate
    recordings = sorted(p.name for p in (tmp_path / "exp4" / "recordings").iterdir())
    assert recordings == ["maddpg_vs_ge_live.rrd", "sources.json"]  # MADDPG's and Go-Explore (live)'s predators, side
    # by side, and the two models they were drawn from
    path = tmp_path / "exp4" / RECORDING
    roots = {chunk.entity_path.split("/")[1] for chunk in RrdReader(path).stream()}
    assert {"maddpg", "go_explore_live", "catches"} <= roots, roots
    stamp = path.stat().st_mtime_ns
    assert write_exp4_recordings(tmp_path / "exp4") == [] and path.stat().st_mtime_ns == stamp, "a recording there is kept"


DESIGN_CELLS_6A2B47E = ("5576d80e37bcb890", "20f241844b327697", "b678abebc1e73678", "cf2c04658c829643", "2e9feb66677445b1", "3f540b3a2a18e1ab", "6756ecbbe8aa933d", "47cb5a11cdb92671", "ce11c53b617ffd5a")
"""sha256 (first 16 hex digits) of each of notebook 07's design cells as committed in 6a2b47e, before any run."""


def test_notebook_07s_design_cells_are_still_those_committed_before_the_runs():
    import hashlib

    cells = json.loads((ROOT / "notebooks" / "07_experiment4.ipynb").read_text())["cells"]
    found = [hashlib.sha256("".join(c["source"]).encode()).hexdigest()[:16] for c in cells]
    positions = [found.index(h) if h in found else None for h in DESIGN_CELLS_6A2B47E]
    assert None not in positions, "a design cell of notebook 07 changed after its results: add a cell, never edit one"
    assert positions == sorted(positions), "notebook 07's design cells are out of their order"
