"""Seeing curiosity: maps of the intrinsic reward over the arena, episodes with it (notebook 02_curiosity).

A *curiosity map* asks: if agent i stood at (x, y), with everything else as it is
in a given world state, how much intrinsic reward would one step from there pay,
on average over its five actions? Where the module has learnt the dynamics, the
map is dark; bright is novelty not yet used up: the raw material of detachment.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from igx_lite.env import N_ACTIONS, GameState, TagGame
from igx_lite.icm import ICM
from igx_lite.maddpg import MADDPG
from igx_lite.rollout import EpisodeTrace, play_episode
from igx_lite.viz.recording_layers import GridLayer


@dataclass(frozen=True)
class CuriosityMap:
    agent: int
    xs: np.ndarray  # (G,) cell centres along x
    ys: np.ndarray  # (G,) along y
    values: np.ndarray  # (G, G) mean intrinsic reward, values[iy, ix]

    @property
    def cell(self) -> float:
        return float(self.xs[1] - self.xs[0])

    def layer(self, name: str, global_step: int, vmax: float | None = None) -> GridLayer:
        """The map as a recording layer at ``world/curiosity/<name>``."""
        X, Y = np.meshgrid(self.xs, self.ys)
        centers = np.stack([X.ravel(), Y.ravel()], axis=1)
        return GridLayer(f"curiosity/{name}", global_step, centers, self.values.ravel(), self.cell, vmin=0.0, vmax=vmax)


def curiosity_map(game: TagGame, icm: ICM, agent: int, state: GameState, grid: int = 31, extent: float = 1.2) -> CuriosityMap:
    """Intrinsic reward of ``agent`` at every cell of a ``grid`` x ``grid`` map of [-extent, extent]^2.

    At each cell the agent stands still there (velocity zero) in ``state``; each of its five
    actions is tried for one step while the others do nothing; the map holds the mean reward.
    The game is restored to ``state`` afterwards.
    """
    if not 0 <= agent < game.n_agents:
        raise ValueError(f"agent = {agent!r} is not allowed: expected 0..{game.n_agents - 1}")
    xs = np.linspace(-extent, extent, grid)
    obs, actions, next_obs = [], [], []
    for y in xs:
        for x in xs:
            pos, vel = state.pos.copy(), state.vel.copy()
            pos[agent], vel[agent] = (x, y), 0.0
            placed = replace(state, pos=pos, vel=vel, t=0)
            for a in range(N_ACTIONS):
                o = game.restore(placed)
                joint = np.zeros(game.n_agents, dtype=np.int64)
                joint[agent] = a
                o2, _, _ = game.step(joint)
                obs.append(o), actions.append(joint), next_obs.append(o2)
    game.restore(state)
    reward = icm.intrinsic_reward(*(torch.from_numpy(np.array(x)) for x in (obs, actions, next_obs)))  # (G*G*5, A)
    values = reward[:, agent].numpy().reshape(grid, grid, N_ACTIONS).mean(axis=2)
    return CuriosityMap(agent, xs, xs.copy(), values)


def play_with_curiosity(game: TagGame, learner: MADDPG, icm: ICM, seed: int, rng: np.random.Generator | None = None) -> EpisodeTrace:
    """One episode of the learner's policy (greedy, or sampled with ``rng``), with every step's
    intrinsic reward kept in ``trace.extras["intrinsic"]`` (T, n_agents)."""
    observations = []

    def policy(obs):
        observations.append(obs)
        return learner.act(obs, rng)

    trace = play_episode(game, policy, seed)
    final = game.observe()
    obs = torch.from_numpy(np.array(observations))
    next_obs = torch.from_numpy(np.array(observations[1:] + [final]))
    intrinsic = icm.intrinsic_reward(obs, torch.from_numpy(trace.actions), next_obs).numpy()
    return replace(trace, extras={"intrinsic": intrinsic})
