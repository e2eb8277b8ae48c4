"""The experiments, as data: what ``python -m igx_lite reproduce`` runs and writes under data/.

So far the reference every learning result is compared against: random play in
the paper's two episode lengths (100 steps: experiments 1 and 3; 20 steps:
experiment 2), with the paper's 3 predators, 1 prey, 2 landmarks, radius 0.5.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from igx_lite.env import CATCH_REWARD, GameConfig
from igx_lite.files import atomic_write_json, provenance
from igx_lite.rollout import random_play

BASELINE_SETTINGS = {"long": GameConfig(max_steps=100), "short": GameConfig(max_steps=20)}


def summarize_returns(returns: np.ndarray, n_predators: int) -> dict:
    """Mean, spread and a 95% confidence interval of episode returns (episodes, n_agents).

    The interval is mean +/- 1.96 standard errors (normal approximation; fine for
    hundreds of episodes). Catches and the prey's boundary penalty follow from the
    rules: every predator gets +10 per predator-prey contact, the prey pays 10 per
    contact plus the penalty.
    """
    n = len(returns)
    predator, prey = returns[:, 0], returns[:, n_predators:].sum(axis=1)
    contacts = predator / CATCH_REWARD
    penalty = -prey - predator

    def stats(x: np.ndarray) -> dict:
        sem = x.std(ddof=1) / math.sqrt(n) if n > 1 else float("nan")
        return {"mean": float(x.mean()), "std": float(x.std(ddof=1)) if n > 1 else 0.0,
                "ci95": [float(x.mean() - 1.96 * sem), float(x.mean() + 1.96 * sem)]}

    return {
        "episodes": n,
        "prey": stats(prey),
        "predator_each": stats(predator),
        "contacts_per_episode": stats(contacts),
        "episodes_with_a_catch": float((contacts > 0).mean()),
        "prey_boundary_penalty": stats(penalty),
    }


def reproduce_baselines(episodes: int = 1000, seed: int = 0, out: str | Path = "data", argv=None) -> dict:
    """Random-play baselines for both episode lengths; writes ``out/baseline/random_play.json``."""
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
    path = atomic_write_json(Path(out) / "baseline" / "random_play.json", record)
    for name, r in results.items():
        print(
            f"random play, {r['max_steps']}-step episodes, {r['episodes']} episodes: "
            f"prey {r['prey']['mean']:.1f} +/- {r['prey']['std']:.1f}, "
            f"predator (each) {r['predator_each']['mean']:.2f} +/- {r['predator_each']['std']:.2f}, "
            f"{100 * r['episodes_with_a_catch']:.0f}% of episodes with a catch"
        )
    print(f"wrote {path}")
    return record
