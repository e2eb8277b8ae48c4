"""The game as a PettingZoo ``ParallelEnv`` (notebook 00_the_game).

A thin face on :class:`igx_lite.env.TagGame` for code written against
PettingZoo: observations, rewards and infos are dicts keyed by agent name, with
mpe2's names (``adversary_0..`` are the predators, ``agent_0..`` the prey).
The kit's own training code uses the array core directly, which is faster.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from igx_lite.env import N_ACTIONS, GameConfig, TagGame


class TagParallelEnv(ParallelEnv):
    """Partially observable simple_tag with PettingZoo's parallel API.

    ``infos[agent]["visible"]`` holds the agent's visibility bits: one bool per
    entity (agents, then landmarks), True where the entity is within view.
    """

    metadata = {"name": "igx_tag_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, config: GameConfig | None = None) -> None:
        self.game = TagGame(config)
        self.possible_agents = list(self.game.agent_names)
        self.agents: list[str] = []
        box = lambda n: spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float32)  # noqa: E731
        self.observation_spaces = {a: box(d) for a, d in zip(self.possible_agents, self.game.obs_dims)}
        self.action_spaces = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self.state_space = box(sum(self.game.obs_dims))

    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs = self.game.reset(seed=seed)
        self.agents = self.possible_agents[:]
        return self._observations(obs), self._infos()

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("the episode is over (or never began); call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step() needs an action for every live agent; missing {missing}")
        joint = np.array([int(actions[a]) for a in self.possible_agents])
        obs, rewards, done = self.game.step(joint)
        names = self.possible_agents
        result = (
            self._observations(obs),
            dict(zip(names, rewards.tolist())),
            dict.fromkeys(names, False),  # the game never terminates early
            dict.fromkeys(names, done),  # it is truncated after max_steps
            self._infos(),
        )
        if done:
            self.agents = []
        return result

    def state(self) -> np.ndarray:
        """The unmasked global state (mpe2's ``state()`` layout)."""
        return self.game.global_state()

    def close(self) -> None:
        pass

    def _observations(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        # Views into a fresh array: the game allocates new observations every step.
        return {a: obs[i, :d] for i, (a, d) in enumerate(zip(self.possible_agents, self.game.obs_dims))}

    def _infos(self) -> dict[str, dict]:
        seen = self.game.visibility()
        return {a: {"visible": seen[i]} for i, a in enumerate(self.possible_agents)}


def parallel_env(**kwargs: Any) -> TagParallelEnv:
    """A PettingZoo ParallelEnv of the game; keyword arguments are :class:`GameConfig` fields.

    >>> env = parallel_env(view_radius=0.5, max_steps=100)
    >>> obs, infos = env.reset(seed=0)
    """
    return TagParallelEnv(GameConfig(**kwargs))
