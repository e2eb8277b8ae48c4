"""Playing trained agents against random ones: is what was learnt more than chance? (notebook 01_maddpg)

A trained team is judged against random play on the same test seeds: trained
predators against a random prey (do they catch it more often than random
predators do?), and a trained prey among random predators (does it keep inside
the arena better than a random prey?).
"""

from __future__ import annotations

import numpy as np

from igx_lite.env import CATCH_REWARD, N_ACTIONS, TagGame
from igx_lite.maddpg import MADDPG


def play_mixed(game: TagGame, learner: MADDPG | None, seeds, random_agents: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(len(seeds), A) episode returns; agents where ``random_agents`` is True act uniformly at random,
    the others greedily with ``learner`` (which may be None when every agent is random)."""
    random_agents = np.asarray(random_agents, dtype=bool)
    returns = []
    for seed in seeds:
        obs, total, done = game.reset(seed=int(seed)), np.zeros(game.n_agents), False
        while not done:
            actions = rng.integers(0, N_ACTIONS, game.n_agents)
            if learner is not None and not random_agents.all():
                actions = np.where(random_agents, actions, learner.act(obs))
            obs, rewards, done = game.step(actions)
            total += rewards
        returns.append(total)
    return np.array(returns)


def role_stats(returns: np.ndarray, n_predators: int) -> dict:
    """Contacts per episode and the prey's boundary penalty, from episode returns (one prey or more)."""
    predator = returns[:, 0]
    return {
        "contacts_per_episode": float((predator / CATCH_REWARD).mean()),
        "episodes_with_a_catch": float((predator > 0).mean()),
        "prey_boundary_penalty": float((-returns[:, n_predators:].sum(axis=1) - predator).mean()),
        "prey_return": float(returns[:, n_predators:].mean(axis=1).mean()),  # mean over prey, as elsewhere
        "predator_return": float(predator.mean()),
    }


def cross_play(game: TagGame, learner: MADDPG, seeds, rng_seed: int = 0) -> dict:
    """The four pairings of trained/random predators and prey on the same seeds."""
    P = game.n_predators
    predators = np.arange(game.n_agents) < P
    pairings = {
        "trained_vs_trained": np.zeros(game.n_agents, bool),
        "trained_predators_vs_random_prey": ~predators,
        "random_predators_vs_trained_prey": predators,
        "random_vs_random": np.ones(game.n_agents, bool),
    }
    return {
        name: role_stats(play_mixed(game, learner, seeds, mask, np.random.default_rng(rng_seed)), P)
        for name, mask in pairings.items()
    }
