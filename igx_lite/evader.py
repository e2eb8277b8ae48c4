"""A fixed prey: a scripted evader that does not learn (notebook 07, experiment 4).

When the prey learns, every change in the predators' results passes through a moving
opponent. Against a fixed prey only the predators learn, and their catches measure what
exploration did for them alone. The evader sees what the paper's prey sees (its own
observation, other agents only within the view radius) and decides by a fixed rule:

    if some predator is visible:   run straight away from the nearest one
    if near the border:            also head back towards the centre
    otherwise:                     stay (no-op)

then takes the discrete move closest in direction to the sum. The rule is deterministic given
the observation, so the game with an evader is as deterministic as without.
"""

from __future__ import annotations

import numpy as np

from igx_lite.env import MOVES

BORDER = 0.8
"""Beyond |x| or |y| = BORDER the evader also steers back (the prey's penalty starts at 0.9)."""


def evader_actions(obs: np.ndarray, n_predators: int, n_landmarks: int, border: float = BORDER) -> np.ndarray:
    """Actions (B,) of the evader for prey observations (B, D) in mpe2's layout: own velocity (2),
    own position (2), landmarks' relative positions (2 each), predators' relative positions (2 each,
    zeros when out of view), padding."""
    obs = np.asarray(obs, dtype=np.float64)
    position = obs[:, 2:4]  # (B, 2)
    start = 4 + 2 * n_landmarks
    rel = obs[:, start : start + 2 * n_predators].reshape(len(obs), n_predators, 2)  # (B, P, 2)
    seen = np.any(rel != 0, axis=2)  # a masked predator reads exactly (0, 0)
    distance = np.where(seen, np.linalg.norm(rel, axis=2), np.inf)  # (B, P)
    nearest = rel[np.arange(len(obs)), distance.argmin(axis=1)]  # (B, 2)
    away = np.where(seen.any(axis=1, keepdims=True), -nearest / np.maximum(distance.min(axis=1, keepdims=True), 1e-9), 0.0)
    near_border = np.abs(position).max(axis=1, keepdims=True) > border
    home = np.where(near_border, -position / np.maximum(np.linalg.norm(position, axis=1, keepdims=True), 1e-9), 0.0)
    direction = away + home  # (B, 2)
    scores = direction @ MOVES[1:].T  # (B, 4): how well each move follows the direction
    return np.where(np.abs(direction).sum(axis=1) > 0, 1 + scores.argmax(axis=1), 0)


class FrozenPolicy:
    """A trained agent's greedy policy, frozen: the actor of agent ``agent`` in a run's ``model.pt``
    (either format), as a rule ``(B, D) observations -> (B,) actions``."""

    def __init__(self, path: str, agent: int) -> None:
        import pickle

        import torch

        from igx_lite.checkpoint import FileError

        try:
            state = torch.load(path, weights_only=True)
            actors = state["actors"] if "actors" in state else state["learner"]["actors"]
        except (OSError, RuntimeError, EOFError, IndexError, KeyError, TypeError, ValueError, pickle.UnpicklingError) as err:
            raise FileError(f"prey_model {path}: not a model.pt or checkpoint.pt that igx_lite wrote "
                            f"({type(err).__name__}: {str(err)[:200]})") from None
        n = len([k for k in actors if k.startswith("weights.")])
        self.layers = [(actors[f"weights.{k}"][agent].double().numpy(), actors[f"biases.{k}"][agent].double().numpy())
                       for k in range(n)]  # each (in, out), (out,) or (1, out)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64)
        for k, (w, b) in enumerate(self.layers):
            x = x @ w + b.reshape(1, -1)
            if k < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return x.argmax(axis=1)
