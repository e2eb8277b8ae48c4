"""The experiments, as data: what ``python -m igx_lite reproduce`` runs and writes under data/.

The paper's three experiments (notebooks 04-06), each a table of methods, and the
reference every learning result is compared against: random play in the paper's
two episode lengths (100 steps: experiments 1 and 3; 20 steps: experiment 2).

Runs are grouped by what they train; an experiment names the groups it shows, so
runs that two experiments share (the paper reuses experiment 1's numbers in its
tables 2 and 3) are trained once. Each group has one folder per seed:
``data/<regime>/<group>/seed_<k>``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from dataclasses import dataclass, replace

from igx_lite.env import GameConfig

from igx_lite.errors import ConfigError
from igx_lite.evaluate import role_returns
from igx_lite.goexplore import GoExploreConfig
from igx_lite.icm import ICMConfig
from igx_lite.lab.files import write_record
from igx_lite.lab.provenance import provenance
from igx_lite.maddpg import PRESETS, MADDPGConfig
from igx_lite.rollout import random_play
from igx_lite.train_config import TrainConfig

EPISODES = 500
"""Training episodes of every run (paper, experiment 1: 500; experiments 2 and 3: unstated, the same)."""
TEST_EPISODES = 100
"""Test episodes after training (paper: 100, each as long as the training episodes)."""


LIVE_ETA = 0.3
"""eta of the live preset, with normalised curiosity: chosen on pilot seeds 900 and 901 (never test
seeds) so that the predators' intrinsic / extrinsic ratio over a run lands in LIVE_RATIO_BAND."""
LIVE_RATIO_BAND = (0.1, 1.0)
"""Curiosity that matters without drowning the game: a predator's mean intrinsic reward between a tenth
of and once its mean |extrinsic| reward, over the run (the predators hold the sparse reward)."""
LIVE_ICM = {"normalise": True, "eta": LIVE_ETA}
"""Curiosity made loud enough to steer (notebook 02): normalised by a running std, scaled by LIVE_ETA."""
LIVE_GOEXPLORE = {"arena_only": True, "repeat_prob": 0.0, "explore_policy": "driver_random"}
"""Exploration phases that stay in the game (notebook 03): cells and phases inside the arena, no action
repeats (a random walk, not a straight flight off the plane), the driver random, the others their policies."""

REGIMES = {
    "default": ("default", False),
    "per-step": ("per-step", False),
    "live": ("default", True),
    "per-step-live": ("per-step", True),
}
"""Regime -> (MADDPG preset, live exploration?). ``default``/``per-step``: the paper's protocol at
Lowe's cadence or one update per step; ``live``/``per-step-live``: the same with LIVE_ICM and
LIVE_GOEXPLORE. What ``--preset`` of ``train`` and ``reproduce`` names."""


def regime_configs(regime: str) -> tuple[MADDPGConfig, ICMConfig, GoExploreConfig]:
    """The MADDPG, curiosity and exploration configs of a regime (before per-group changes)."""
    if regime not in REGIMES:
        raise ConfigError(f"preset = {regime!r} is not allowed: expected one of {', '.join(REGIMES)}")
    preset, live = REGIMES[regime]
    return (PRESETS[preset], ICMConfig(**LIVE_ICM) if live else ICMConfig(),
            GoExploreConfig(**LIVE_GOEXPLORE) if live else GoExploreConfig())


def group_config(group: str, seed: int, preset: str = "default", episodes: int = EPISODES) -> TrainConfig:
    """The training run of ``group`` (e.g. "long_igx50": 100-step episodes, I-Go-Explore, 50 exploration steps)
    in regime ``preset`` (see REGIMES)."""
    length, method = group.split("_", 1)
    steps = {"long": 100, "short": 20}[length]
    explore = 50
    if method.startswith("igx"):
        explore, method = int(method[3:]), "igx"
    maddpg, icm, goexplore = regime_configs(preset)
    if method == "maddpg":  # nothing live in it: the very run of the paper's regime (see group_regime)
        icm, goexplore = ICMConfig(), GoExploreConfig()
    return TrainConfig(method=method, episodes=episodes, seed=seed, game=GameConfig(max_steps=steps),
                       maddpg=maddpg, icm=icm, goexplore=replace(goexplore, explore_steps=explore),
                       test_episodes=TEST_EPISODES)


def group_regime(group: str, preset: str) -> str:
    """The regime folder that holds ``group``'s runs: a live regime changes curiosity and exploration
    only, so its MADDPG runs are the paper regime's (same config), trained once."""
    if REGIMES[preset][1] and group.split("_", 1)[1] == "maddpg":
        return next(r for r, v in REGIMES.items() if v == (REGIMES[preset][0], False))
    return preset


@dataclass(frozen=True)
class Experiment:
    name: str
    claim: str  # what the paper claims, quoted
    columns: dict  # column label -> run group
    paper: dict  # column label -> (prey, predator each) from the paper's table (None: not in the paper)


EXPERIMENTS = {
    "exp1": Experiment(
        "exp1",
        "With the same parameter setups for the training process in ICM and I-Go-Explore, I-Go-Explore has "
        "higher average rewards during the test",
        {"ICM": "long_icm", "I-Go-Explore": "long_igx50", "MADDPG": "long_maddpg"},
        {"ICM": (-786.62, 16.76), "I-Go-Explore": (-268.83, 8.88), "MADDPG": None},
    ),
    "exp2": Experiment(
        "exp2",
        "there is little difference between the two models in the test environment. Indeed, in the shorter "
        "steps of training, ICM method showed better performance in prey agent",
        {"ICM (long)": "long_icm", "I-Go-Explore (long)": "long_igx50", "ICM (short)": "short_icm",
         "I-Go-Explore (short)": "short_igx10"},
        {"ICM (long)": (-786.62, 16.76), "I-Go-Explore (long)": (-268.83, 8.88), "ICM (short)": (-15.66, 10.70),
         "I-Go-Explore (short)": (-22.96, 7.77)},
    ),
    "exp3": Experiment(
        "exp3",
        "for prey agent, go-explore ICM model with a shorter exploration phase has a better test performance",
        {"ICM": "long_icm", "I-Go-Explore (50 steps)": "long_igx50", "I-Go-Explore (10 steps)": "long_igx10"},
        {"ICM": (-786.62, 16.76), "I-Go-Explore (50 steps)": (-268.83, 8.88), "I-Go-Explore (10 steps)": (-143.10, 14.14)},
    ),
}


def groups_of(names) -> list[str]:
    """The run groups the named experiments need, each once, in a stable order."""
    seen = []
    for name in names:
        for group in EXPERIMENTS[name].columns.values():
            if group not in seen:
                seen.append(group)
    return seen

BASELINE_SETTINGS = {"long": GameConfig(max_steps=100), "short": GameConfig(max_steps=20)}


def summarize_returns(returns: np.ndarray, n_predators: int) -> dict:
    """Mean, spread and a 95% confidence interval of episode returns (episodes, n_agents), by role
    (:func:`igx_lite.evaluate.role_returns` counts the catches and the prey's boundary penalty).

    The interval is mean +/- 1.96 standard errors (normal approximation; fine for
    hundreds of episodes).
    """
    n = len(returns)
    roles = role_returns(returns, n_predators)

    def stats(x: np.ndarray) -> dict:
        sem = x.std(ddof=1) / math.sqrt(n) if n > 1 else float("nan")
        return {"mean": float(x.mean()), "std": float(x.std(ddof=1)) if n > 1 else 0.0,
                "ci95": [float(x.mean() - 1.96 * sem), float(x.mean() + 1.96 * sem)]}

    return {
        "episodes": n,
        "prey": stats(roles["prey"]),
        "predator_each": stats(roles["predator_each"]),
        "contacts_per_episode": stats(roles["contacts_per_episode"]),
        "episodes_with_a_catch": float((roles["contacts_per_episode"] > 0).mean()),
        "prey_boundary_penalty": stats(roles["prey_boundary_penalty"]),
    }


def reproduce_baselines(episodes: int = 1000, seed: int = 0, out: str | Path = "data", argv=None) -> dict:
    """Random-play baselines for both episode lengths; writes ``out/baseline/random_play.json`` unless it holds
    the same numbers already (its timings and provenance are then those of the run that wrote it)."""
    results = {}
    for name, config in tqdm(BASELINE_SETTINGS.items(), desc="random play", unit="setting"):
        start = time.perf_counter()
        returns = random_play(config, episodes, seed=seed)
        results[name] = {"max_steps": config.max_steps, "seconds": round(time.perf_counter() - start, 2)}
        results[name].update(summarize_returns(returns, config.n_predators))
    record = {
        "what": "uniformly random actions for every agent; episode k resets with seed seed+k",
        "config": {name: vars(cfg) for name, cfg in BASELINE_SETTINGS.items()},
        "seed": seed,
        "results": results,
        "provenance": provenance(argv or ["python", "-m", "igx_lite", "reproduce"]),
    }
    path = Path(out) / "baseline" / "random_play.json"
    written = write_record(path, record, volatile=("seconds", "provenance"))
    for name, r in results.items():
        print(
            f"random play, {r['max_steps']}-step episodes, {r['episodes']} episodes: "
            f"prey {r['prey']['mean']:.1f} +/- {r['prey']['std']:.1f}, "
            f"predator (each) {r['predator_each']['mean']:.2f} +/- {r['predator_each']['std']:.2f}, "
            f"{100 * r['episodes_with_a_catch']:.0f}% of episodes with a catch"
        )
    print(f"wrote {path}" if written else f"{path}: the same numbers, kept as it is")
    return record
