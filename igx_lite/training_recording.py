"""Recording a training run: episodes, exploration phases, archives and the policy's cells (notebook 03).

Hand a :class:`TrainingRecorder` to ``Trainer.train(on_episode=...)``; every
``every`` episodes it keeps the training episode and, for I-Go-Explore, the
exploration phase that followed it, and a picture of the cells at that moment:

* ``world/agents/...``: the training episode, on the game's usual entities;
* ``world/exploration/<agent>``: the exploration phase's path from the cell it
  returned to, its own segment, shown until the next recorded phase;
* ``world/archive/<agent>``: every cell of the agent's archive, coloured by the
  training episode in which it was found (dark: early, bright: recent);
* ``world/frontier/<agent>``: the archive's cells found since the previous picture;
* ``world/policy_cells/<agent>``: the arena cells the agent's own policy has ever
  visited, coloured by how long ago it last went there (bright: abandoned long
  ago). Under curiosity alone, watch the bright part grow: detachment.

Everything sits on the ``global_step`` timeline (training steps, exploration
included), so a reader scrubs through training and watches the cells change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from igx_lite.recording import GridLayer, PathLayer, write_episodes
from igx_lite.rollout import EpisodeTrace


def _visibility(positions: np.ndarray, n_agents: int, radius) -> np.ndarray:
    """(T + 1, A, E) who sees whom, from positions (for the trace; the recording draws view circles)."""
    d = np.linalg.norm(positions[:, None, :, :] - positions[:, :n_agents, None, :], axis=-1)
    return d <= (np.inf if radius is None else radius)


class TrainingRecorder:
    def __init__(self, every: int = 25) -> None:
        if every < 1:
            raise ValueError(f"every = {every!r} is not allowed: expected an integer >= 1")
        self.every = every
        self.traces, self.starts, self.episodes, self.layers, self.paths = [], [], [], [], []
        self._known = None  # archive cells at the previous picture, per agent

    def __call__(self, trainer) -> None:
        episode = trainer.episode - 1  # the episode that just ended
        if episode % self.every:
            return
        ep, game = trainer.last_episode, trainer.game
        visible = _visibility(ep["positions"], game.n_agents, game.config.view_radius)
        self.traces.append(EpisodeTrace(ep["seed"], ep["actions"], ep["positions"], ep["rewards"], visible))
        self.starts.append(ep["global_step"])
        self.episodes.append(episode)
        after = ep["global_step"] + len(ep["actions"])  # the frame where the episode ends
        self._picture(trainer, episode, after)
        phase = ep["phase"]
        if phase is not None and phase["steps"] > 0:
            self.paths.append((after, phase["positions"][:, : game.n_agents]))

    def _picture(self, trainer, episode: int, step: int) -> None:
        size = trainer.config.goexplore.cell_size
        names = trainer.game.agent_names
        for i, name in enumerate(names):
            seen = trainer.coverage.last_seen[i]
            if seen:
                cells = np.array(list(seen), dtype=float)
                age = episode - np.array(list(seen.values()), dtype=float)
                self.layers.append(GridLayer(f"policy_cells/{name}", step, (cells + 0.5) * size, age, size, vmin=0.0))
        if trainer.explorer is None:
            return
        known = []
        for i, (name, archive) in enumerate(zip(names, trainer.explorer.archives)):
            cells = list(archive.entries)
            known.append(set(cells))
            if not cells:
                continue
            centers = (np.array(cells, dtype=float) + 0.5) * size
            found = np.array([archive.entries[c].found for c in cells], dtype=float)
            self.layers.append(GridLayer(f"archive/{name}", step, centers, found, size, vmin=0.0,
                                         vmax=float(trainer.config.episodes)))
            new = [c for c in cells if self._known is None or c not in self._known[i]]
            if new:
                self.layers.append(GridLayer(f"frontier/{name}", step, (np.array(new, dtype=float) + 0.5) * size,
                                             np.ones(len(new)), size, vmin=0.0, vmax=1.0))
        self._known = known

    def write(self, path: str | Path, trainer) -> Path:
        """Write what was kept to ``path`` (an .rrd file), with exploration phases as their own segments."""
        paths = [PathLayer("exploration", step, points) for step, points in self.paths]
        return write_episodes(path, trainer.game.scene(), self.traces, global_steps=self.starts,
                              episodes=self.episodes, layers=self.layers + paths,
                              recording_id=f"training/{trainer.config.method}/{trainer.config.seed}")
