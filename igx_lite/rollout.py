"""Playing whole episodes of the game and keeping what happened (notebook 00_the_game).

An :class:`EpisodeTrace` is what recordings, plots and baselines read: the reset
seed and joint actions (enough to replay the episode exactly), the positions of
every entity at every frame, and every agent's rewards.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from igx_lite.env import N_ACTIONS, GameConfig, TagGame

# A policy maps the observations (n_agents, max_obs_dim) to a joint action (n_agents,).
Policy = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class EpisodeTrace:
    """One episode, frame by frame. Frame 0 is the reset; frame t follows step t."""

    seed: int | None  # reset seed (None: the game's generator continued)
    actions: np.ndarray  # (T, n_agents) int64 joint actions
    positions: np.ndarray  # (T + 1, n_entities, 2)
    rewards: np.ndarray  # (T, n_agents) extrinsic reward of each step
    visible: np.ndarray  # (T + 1, n_agents, n_entities) bool: who sees whom
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    """Further per-agent series of shape (T, n_agents), e.g. intrinsic rewards."""

    @property
    def length(self) -> int:
        return len(self.actions)

    @property
    def returns(self) -> np.ndarray:
        """(n_agents,) each agent's episode return (sum of extrinsic rewards)."""
        return self.rewards.sum(axis=0)


def random_policy(n_agents: int, rng: np.random.Generator) -> Policy:
    """Uniformly random discrete actions, drawn from ``rng``."""
    return lambda obs: rng.integers(0, N_ACTIONS, n_agents)


def play_episode(game: TagGame, policy: Policy, seed: int | None = None) -> EpisodeTrace:
    """Reset ``game`` with ``seed`` and play ``policy`` until the episode ends."""
    obs = game.reset(seed=seed)
    positions, visible, actions, rewards = [game.pos.copy()], [game.visibility()], [], []
    done = False
    while not done:
        a = np.asarray(policy(obs), dtype=np.int64)
        obs, r, done = game.step(a)
        actions.append(a)
        rewards.append(r)
        positions.append(game.pos.copy())
        visible.append(game.visibility())
    return EpisodeTrace(seed, np.array(actions), np.array(positions), np.array(rewards), np.array(visible))


def replay(game: TagGame, seed: int, actions: np.ndarray, every: bool = False) -> np.ndarray:
    """Reset with ``seed`` and apply the joint ``actions`` (T, n_agents); returns the last observation,
    or with ``every`` all T + 1 of them, the reset's first: (T + 1, n_agents, obs_dim).

    Deterministic: the game has no noise, so this reaches exactly the state the
    actions reached the first time (Go-Explore's "return" by replay).
    """
    obs = game.reset(seed=seed)
    seen = [obs] if every else None
    for a in actions:
        obs, _, _ = game.step(a)
        if every:
            seen.append(obs)
    return np.array(seen) if every else obs


def random_play(config: GameConfig, episodes: int, seed: int = 0) -> np.ndarray:
    """(episodes, n_agents) episode returns of uniformly random play.

    Episode ``k`` resets with seed ``seed + k``; actions come from one generator
    seeded with ``seed``, so the whole table is reproducible.
    """
    if episodes < 1:
        raise ValueError(f"episodes = {episodes!r} is not allowed: expected an integer >= 1")
    game = TagGame(config)
    policy = random_policy(game.n_agents, np.random.default_rng(seed))
    return np.array([play_episode(game, policy, seed + k).returns for k in range(episodes)])
