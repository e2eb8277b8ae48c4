"""Benchmarks: how fast the kit's pieces run, measured against a peer where one exists.

``python -m igx_lite bench env`` times this kit's game and mpe2's simple_tag_v3
side by side in one process, with the same random joint actions, one game,
episodes of 100 steps; it reports steps per second and their ratio.
"""

from __future__ import annotations

import platform
import time
from dataclasses import dataclass

import numpy as np

from igx_lite.env import GameConfig, TagGame
from igx_lite.files import machine
from igx_lite.parallel import parallel_env


@dataclass(frozen=True)
class EnvBenchResult:
    steps: int
    repeats: int
    kit_core: float  # steps per second, array API (TagGame.step)
    kit_parallel: float  # steps per second, PettingZoo dict API (igx_lite.env.parallel_env)
    mpe2_parallel: float  # steps per second, mpe2's simple_tag_v3.parallel_env

    @property
    def core_ratio(self) -> float:
        return self.kit_core / self.mpe2_parallel

    @property
    def parallel_ratio(self) -> float:
        return self.kit_parallel / self.mpe2_parallel


def _best_rate(run, steps: int, repeats: int) -> float:
    """Steps per second of the fastest of ``repeats`` runs (the least disturbed one)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return steps / best


def bench_env(steps: int = 20_000, repeats: int = 3, seed: int = 0, max_steps: int = 100) -> EnvBenchResult:
    """Time ``steps`` random joint steps of each game (resetting every ``max_steps``)."""
    from mpe2 import simple_tag_v3

    if steps < 1 or repeats < 1:
        raise ValueError(f"steps and repeats must be >= 1; got steps={steps}, repeats={repeats}")
    config = GameConfig(max_steps=max_steps)
    actions = np.random.default_rng(seed).integers(0, 5, (steps, config.n_agents))
    names = TagGame(config).agent_names
    action_dicts = [dict(zip(names, a.tolist())) for a in actions]  # built outside the timing

    game = TagGame(config)

    def kit_core():
        game.reset(seed=seed)
        for a in actions:
            if game.done:
                game.reset()
            game.step(a)

    kit_env = parallel_env(max_steps=max_steps)
    mpe_env = simple_tag_v3.parallel_env(max_cycles=max_steps)

    def loop(env):
        def run():
            env.reset(seed=seed)
            for a in action_dicts:
                if not env.agents:
                    env.reset()
                env.step(a)

        return run

    try:
        return EnvBenchResult(
            steps,
            repeats,
            kit_core=_best_rate(kit_core, steps, repeats),
            kit_parallel=_best_rate(loop(kit_env), steps, repeats),
            mpe2_parallel=_best_rate(loop(mpe_env), steps, repeats),
        )
    finally:
        mpe_env.close()


def format_env_result(r: EnvBenchResult) -> str:
    return "\n".join(
        [
            f"game speed, one game, random actions, {r.steps} steps, best of {r.repeats}\n  ({machine()}, Python {platform.python_version()})",
            f"  igx_lite TagGame.step (arrays)      {r.kit_core:10,.0f} steps/s   {r.core_ratio:5.1f}x mpe2",
            f"  igx_lite parallel_env (PettingZoo)  {r.kit_parallel:10,.0f} steps/s   {r.parallel_ratio:5.1f}x mpe2",
            f"  mpe2 simple_tag_v3.parallel_env     {r.mpe2_parallel:10,.0f} steps/s    1.0x",
        ]
    )
