"""Recording a training run: episodes, exploration phases, archives, the policy's cells and detachment (notebook 03).

Hand a :class:`TrainingRecorder` to ``Trainer.train(on_episode=...)``; after every
``every``-th episode (and after the last) it keeps that training episode and, for
I-Go-Explore, the exploration phase that followed it, and a **picture** of the
cells at that moment: the archive, the policy's cells and the detached cells, all
three of the same moment, labelled on the ``episode`` timeline by the number of
episodes played (25, 50, ..., 500), as is the recorded episode (the 25th, the 50th, ...). The detached cells are exactly those that the
evaluation after that episode counts, so ``every`` should be a multiple of the
run's ``eval_every`` (the default 25 is, of 5):

* ``world/agents/...``: the training episode, on the game's usual entities;
* ``world/exploration/<agent>``: the exploration phase's path from the cell it
  returned to, its own segment, shown until the next recorded phase;
* ``world/archive/<agent>``: every cell of the agent's archive, coloured (viridis)
  by the training episode in which it was found, on one log scale from 0 to the
  run's last episode (dark: early, bright: late);
* ``world/frontier/<agent>``: the archive's cells found since the previous picture,
  in one colour (cyan);
* ``world/policy_cells/<agent>``: the arena cells the agent's own policy has ever
  visited, coloured (magma reversed) by how many episodes ago it last went there, on
  one scale from 0 to the run's length (bright: lately, so that where the policy goes
  now stands out; dark: long ago);
* ``world/policy_cells/<agent>/detached``: the **detachment layer**, in one warning
  colour (orange): the cells the policy has visited but not within the recent
  window, exactly the cells that ``detachment_<agent>`` of ``metrics.csv`` counts
  (:meth:`igx_lite.detachment.Coverage.detached_cells`), at every picture;
* ``metrics/<agent>/<key>``: per agent, at every evaluation, ``detachment``,
  ``cells_ever``, ``cells_recent`` and (I-Go-Explore) ``archive_size``, named in words
  (:data:`METRIC_WORDS`);
* ``legend``: what every colour means.

Everything sits on the ``episode`` timeline (the default one) and on ``global_step``
(training steps, exploration included). The default layout (:func:`training_blueprint`)
has three tabs: the pictures (a column per agent, a row per idea, at the arena's
scale), the curves, and the whole archives zoomed out.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import torch

from igx_lite.env import Scene, TagGame
from igx_lite.rollout import EpisodeTrace, replay
from igx_lite.viz.episode_layout import VIEW_BOUNDS_HALF, VIEW_MARGIN, unlabelled
from igx_lite.viz.recording import role_names, write_episodes
from igx_lite.viz.recording_layers import (ARCHIVE_CELL, DETACHED_CELL, FRONTIER_CELL, POLICY_CELL, GridLayer,
                                           PathLayer, SeriesLayer, TextLayer)

ARCHIVE_COLORMAP = "viridis"
"""The archive's cells, by the episode in which they were found."""
POLICY_COLORMAP = "magma_r"
"""The policy's cells, by how many episodes ago the policy last went there: bright lately, dark long ago."""
FRONTIER_COLOR = (0.0, 0.85, 1.0)
"""Cells new in the archive since the previous picture (cyan)."""
DETACHED_COLOR = (1.0, 0.35, 0.0)
"""The warning colour of the detachment layer (orange)."""
METRICS = {  # key of metrics.csv (without the agent) -> colour of its line
    "detachment": DETACHED_COLOR,
    "cells_ever": (0.35, 0.35, 0.35),
    "cells_recent": (0.2, 0.45, 0.85),
    "archive_size": (0.13, 0.57, 0.55),
}
"""The time series recorded per agent at every evaluation, one colour per meaning."""
METRIC_WORDS = {
    "detachment": "detachment (share of cells ever, not visited lately)",
    "cells_ever": "cells ever visited",
    "cells_recent": "cells visited lately",
    "archive_size": "cells in the archive",
}
"""How each metric's line is named in the recording (its legend and hover): in words, not its key."""
CURVES = {  # a plot per agent: its title's first word -> (the metrics it draws, what its y axis counts)
    "detachment": (("detachment",), "share"),
    "cells": (("cells_ever", "cells_recent"), "cells"),
    "archive size": (("archive_size",), "cells"),
}
CELLS_LEGEND = "RightBottom"
"""Where the cells plot's legend sits: below its lines, which run near the top (a plot of one line has none: its
title names it)."""
"""The curves tab's plots per agent: detachment alone, the two counts it is made of together, and the archive's
size alone (it grows to some thousands and would flatten the two counts). Every x axis counts episodes played."""
ARCHIVE_SCALE = "log"
"""The archive's cells are coloured on a log scale of the episode they were found in (0 dark, 10 blue, the last
bright; :class:`~igx_lite.viz.recording_layers.GridLayer`'s ``scale``): most cells are found early, and on a linear
scale the last picture was a wall of one dark colour."""
MAP_ARENA_LINE = 0.02
"""Half-width of the arena's border in the pictures and the whole archive, in arena units: drawn over the cells."""
CELL_DISC = 0.4
"""A cell's disc has a radius of this share of the cell's side: gaps between the discs (0.5 closes them), where
the arena's border shows through."""
OPENS = "following"
"""How the time panel opens (rerun's play state): following, on the last picture, i.e. playing; Space pauses it."""
SPACE_DOES = {"following": "pauses", "playing": "pauses", "paused": "plays"}
"""What the Space key does first in each play state the viewer opens in (Space toggles play and pause)."""
CURIOSITY_COLOR = (0.55, 0.25, 0.75)
"""The curiosity series: each recorded episode's mean intrinsic reward per step, per agent."""


def _visibility(positions: np.ndarray, n_agents: int, radius) -> np.ndarray:
    """(T + 1, A, E) who sees whom, from positions (for the trace; the recording draws view circles)."""
    d = np.linalg.norm(positions[:, None, :, :] - positions[:, :n_agents, None, :], axis=-1)
    return d <= (np.inf if radius is None else radius)


def _centers(cells, size: float) -> np.ndarray:
    """(N, 2) centres of grid cells (integer pairs) of side ``size``."""
    return (np.array(sorted(cells), dtype=float).reshape(-1, 2) + 0.5) * size


class TrainingRecorder:
    def __init__(self, every: int = 25) -> None:
        if every < 1:
            raise ValueError(f"every = {every!r} is not allowed: expected an integer >= 1")
        self.every = every
        self.traces, self.starts, self.episodes, self.layers, self.paths = [], [], [], [], []
        self._known = None  # archive cells at the previous picture, per agent
        self._step_at = {}  # trainer.episode -> global step (exploration included) when it was reached
        self.detached = {}  # episodes played at a picture -> the detached cells of each agent, as pictured
        self.curiosity = []  # per recorded episode (methods with curiosity): each agent's mean intrinsic reward

    def __call__(self, trainer) -> None:
        self._step_at[trainer.episode] = trainer.env_steps + trainer.explore_steps
        done = trainer.episode  # episodes played, the one that just ended included
        if done % self.every and done != trainer.config.episodes:
            return
        ep, game = trainer.last_episode, trainer.game
        visible = _visibility(ep["positions"], game.n_agents, game.config.view_radius)
        trace = EpisodeTrace(ep["seed"], ep["actions"], ep["positions"], ep["rewards"], visible)
        if trainer.curiosity is not None:
            trace = self._with_curiosity(trainer, trace)
        self.traces.append(trace)
        self.starts.append(ep["global_step"])
        self.episodes.append(done)  # on the episode timeline, episodes are counted from 1: this is the done-th
        after = ep["global_step"] + len(ep["actions"])  # the frame where the episode ends and its phase starts
        self._picture(trainer, done, self._step_at[done])  # after the phase: the archive holds its cells
        phase = ep["phase"]
        if phase is not None and phase["steps"] > 0:
            self.paths.append((after, done, phase["positions"][:, : game.n_agents]))

    def _with_curiosity(self, trainer, trace: EpisodeTrace) -> EpisodeTrace:
        """The episode's intrinsic rewards as the curiosity module sees them now, at the episode's end: the
        episode is replayed in a game of its own (the trainer's is not touched) to get its observations, and
        the module only reads (its running statistics do not move)."""
        game = TagGame(trainer.config.game)
        replayed = replay(game, trace.seed, trace.actions, every=True)  # (T + 1, A, D)
        if not np.array_equal(game.snapshot().pos, trace.positions[-1]):
            raise RuntimeError("the recorded episode does not replay to the same positions; cannot add its curiosity")
        obs = torch.from_numpy(replayed[:-1])
        intrinsic = trainer.curiosity.intrinsic_reward(obs, torch.from_numpy(trace.actions), torch.from_numpy(replayed[1:]))
        intrinsic = intrinsic.numpy()
        self.curiosity.append(intrinsic.mean(axis=0))  # (A,): this episode's mean per step
        return replace(trace, extras={"intrinsic": intrinsic})

    def _detached(self, trainer, done: int, step: int) -> None:
        """Each agent's detached cells as the evaluation after episode ``done`` will count them: that
        evaluation closes the coverage's interval (``interval_row``) before it counts, so the same is done
        here to a copy (the trainer's coverage is not touched)."""
        coverage, size = copy.deepcopy(trainer.coverage), trainer.config.goexplore.cell_size
        coverage.interval_row(trainer.game.agent_names)
        self.detached[done] = []
        for i, name in enumerate(trainer.game.agent_names):
            cells = coverage.detached_cells(i)
            self.detached[done].append(cells)
            last = np.array([coverage.last_seen[i].get(c, -1) for c in sorted(cells)], dtype=float)
            self.layers.append(GridLayer(f"policy_cells/{name}/detached", step, _centers(cells, size), last, size,
                                         color=DETACHED_COLOR, episode=done, class_id=DETACHED_CELL, disc=CELL_DISC))

    def _picture(self, trainer, episode: int, step: int) -> None:
        """The archive, the policy's cells and the detached cells after ``episode`` episodes, at ``step``."""
        size, last = trainer.config.goexplore.cell_size, float(trainer.config.episodes)
        names = trainer.game.agent_names
        self._detached(trainer, episode, step)
        for i, name in enumerate(names):
            seen = trainer.coverage.last_seen[i]
            cells = sorted(seen)
            age = (episode - 1) - np.array([seen[c] for c in cells], dtype=float)  # 0: the episode just played
            self.layers.append(GridLayer(f"policy_cells/{name}", step, _centers(cells, size), age, size, vmin=0.0,
                                         vmax=last, colormap=POLICY_COLORMAP, episode=episode, class_id=POLICY_CELL,
                                         disc=CELL_DISC))
        if trainer.explorer is None:
            return
        known = []
        for i, (name, archive) in enumerate(zip(names, trainer.explorer.archives)):
            cells = sorted(archive.entries)
            known.append(set(cells))
            found = np.array([archive.entries[c].found for c in cells], dtype=float)
            self.layers.append(GridLayer(f"archive/{name}", step, _centers(cells, size), found, size, vmin=0.0,
                                         vmax=last, colormap=ARCHIVE_COLORMAP, episode=episode, scale=ARCHIVE_SCALE,
                                         class_id=ARCHIVE_CELL, disc=CELL_DISC))
            new = [c for c in cells if self._known is None or c not in self._known[i]]
            self.layers.append(GridLayer(f"frontier/{name}", step, _centers(new, size), np.ones(len(new)), size,
                                         color=FRONTIER_COLOR, episode=episode, class_id=FRONTIER_CELL, disc=CELL_DISC))
        self._known = known

    def _metrics(self, trainer) -> list[SeriesLayer]:
        """Per agent and key of :data:`METRICS`, its value at every evaluation this recorder saw."""
        rows = [row for row in trainer.metrics if row["episode"] in self._step_at]
        steps = np.array([self._step_at[row["episode"]] for row in rows], dtype=np.int64)
        episodes = np.array([row["episode"] for row in rows], dtype=np.int64)
        series = []
        for name, role in zip(trainer.game.agent_names, role_names(trainer.game.scene())):
            for key, color in METRICS.items():
                if rows and f"{key}_{name}" in rows[0]:
                    values = np.array([row[f"{key}_{name}"] for row in rows], dtype=float)
                    series.append(SeriesLayer(f"metrics/{name}/{key}", steps, values, f"{role}: {METRIC_WORDS[key]}",
                                              color, episodes))
        if self.curiosity:  # one point per recorded episode, at the step where it ended
            ends = np.array([start + len(t.actions) for start, t in zip(self.starts, self.traces)], dtype=np.int64)
            means = np.array(self.curiosity)  # (recorded episodes, A)
            for i, (name, role) in enumerate(zip(trainer.game.agent_names, role_names(trainer.game.scene()))):
                series.append(SeriesLayer(f"metrics/{name}/curiosity", ends, means[:, i],
                                          f"{role}: curiosity (mean intrinsic reward per step)", CURIOSITY_COLOR,
                                          np.array(self.episodes, dtype=np.int64)))
        return series

    def write(self, path: str | Path, trainer) -> Path:
        """Write what was kept to ``path`` (an .rrd file), with :func:`training_blueprint` as its layout."""
        self._step_at[trainer.episode] = trainer.env_steps + trainer.explore_steps
        scene = trainer.game.scene()
        paths = [PathLayer("exploration", step, points, episode) for step, episode, points in self.paths]
        archive = [layer.centers for layer in self.layers if layer.path.startswith("archive/") and len(layer.centers)]
        half = VIEW_BOUNDS_HALF if not archive else max(VIEW_BOUNDS_HALF, VIEW_MARGIN * np.abs(np.concatenate(archive)).max())
        layout = training_blueprint(scene, trainer.explorer is not None, trainer.config.episodes, half,
                                    has_curiosity=bool(self.curiosity), arena_cells=arena_cells(trainer.config.goexplore.cell_size))
        legend = TextLayer("legend", legend_text(trainer.config.episodes, trainer.explorer is not None, self.every))
        return write_episodes(path, scene, self.traces, global_steps=self.starts, episodes=self.episodes,
                              layers=self.layers + paths + self._metrics(trainer) + [legend],
                              recording_id=f"training/{trainer.config.method}/{trainer.config.seed}",
                              default_blueprint=layout)


def arena_cells(cell_size: float) -> int:
    """How many grid cells of side ``cell_size`` the arena holds: the most that cells_ever can count (the coverage
    counts cells inside the arena only, :mod:`igx_lite.detachment`)."""
    from igx_lite.goexplore import ARENA, cells_of

    xs = np.linspace(-ARENA, ARENA, 100_001)[1:-1, None]  # (n, 1): across the arena, its border left out
    return len(np.unique(cells_of(xs, cell_size))) ** 2


def space_words(opens: str = OPENS) -> str:
    """The legend's sentence on the time bar and the Space key, for a viewer that opens in the play state ``opens``."""
    if SPACE_DOES[opens] == "pauses":
        return ("The viewer opens on the last picture, playing: Space pauses it (and plays it again); paused, click "
                "the time bar below to go back to an earlier picture.")
    return "The viewer opens on the first picture, paused: Space plays it (and pauses it again)."


def legend_text(episodes: int, has_archive: bool, every: int = 25) -> str:
    """The legend beside the views: what each colour means, its fixed scale, and when the pictures are."""
    lines = ["## Legend", "",
             f"Pictures after every {every} episodes (the episode timeline counts the episodes played); all "
             f"three rows show the same moment. Scales are fixed over the whole run. +y is up. {space_words()}", ""]
    if has_archive:
        lines += [f"- **Archive** ({ARCHIVE_COLORMAP}, log scale): episode the cell was found, 0 (dark), 10 (blue), "
                  f"{episodes} (bright); the arena's part here, every cell in the *whole archive* tab.",
                  "- **Frontier** (cyan): cells new in the archive since the previous picture.",
                  "- **Exploration**: the phase after the recorded episode, in the agent's colour."]
    lines += [f"- **Policy cells** (magma, reversed): episodes since the policy last went there, "
              f"0 (bright) to {episodes} (dark); arena cells only.",
              "- **Detached** (orange): visited by the policy, but not in the recent window: "
              "the cells that `detachment` counts (detachment = detached / cells ever).",
              "- Agents: predators red, magenta, violet; the prey green; landmarks grey. Hover any disc for its "
              "name, class and value. The *curves* tab plots every evaluation."]
    return "\n".join(lines)


OPEN_AT = 0.5
"""Where in the run a viewer should open the training recording: the picture nearest this fraction of the
episodes (:func:`open_at`). Rerun's blueprint can open a recording on its first frame (paused) or its last
(following), with no setting for a time between: the stored layout opens on the last picture, and inline the
widget's ``set_time_ctrl`` moves the cursor here (notebook 03)."""


def open_at(episodes: int, every: int = 25) -> int:
    """The picture (episodes played, a multiple of ``every``) nearest ``OPEN_AT`` of a run of ``episodes``."""
    return max(every, int(round(OPEN_AT * episodes / every)) * every)


def training_blueprint(scene: Scene, has_archive: bool, episodes: int, archive_half: float,
                       has_curiosity: bool = False, active_tab: int = 0, arena_cells: int | None = None) -> rrb.Blueprint:
    """Made for a first look, in three tabs. **Pictures**: a column per agent and a row per idea (the
    archive, the policy's cells, the detached cells), every view at the arena's scale, titles that begin
    with what the row shows ("detached · predator 0"), and the legend beside them. **Curves**: per agent its
    detachment, its cell counts and (with curiosity) its curiosity, as tall plots with their legends in a
    corner. **Whole archive** (I-Go-Explore): each archive zoomed out to all its cells. The side panels start
    collapsed, and the timeline on ``episode``, following: the viewer opens on the last picture. ``active_tab``: the
    tab it opens on (0: the pictures); ``arena_cells``: how many cells the arena holds, the most either count reaches
    (its plot's y axis reaches a little beyond)."""
    arena = rrb.VisualBounds2D(x_range=[-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF], y_range=[-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF])
    wide = rrb.VisualBounds2D(x_range=[-archive_half, archive_half], y_range=[-archive_half, archive_half])
    scenery = ["+ /world/arena", "+ /world/landmarks/**", "+ /world/agents/**"]
    # Small views: the agents' name labels would cover the cells (and, zoomed out to the archive, each other).
    # The legend names the colours; hovering a disc names it.
    agents = list(zip(scene.names[: scene.n_agents], role_names(scene)))
    no_legend, counts_legend = rrb.PlotLegend(visible=False), rrb.PlotLegend(corner=CELLS_LEGEND)
    # The arena's cells bound both counts: the y axis reaches a little beyond, so that cells_ever, which reaches
    # them all, is not drawn on the plot's edge.
    counts_axis = None if arena_cells is None else rrb.ScalarAxis(range=(0.0, 1.1 * arena_cells))

    # The arena's border drawn wider than in an episode's arena: in these small views a 2-pixel line over the cells.
    overrides = {**unlabelled(scene), "world/arena": [rr.LineStrips2D.from_fields(radii=MAP_ARENA_LINE)]}

    def view(title: str, contents, bounds=arena) -> rrb.Spatial2DView:
        return rrb.Spatial2DView(name=title, origin="world", contents=[*scenery, *contents], visual_bounds=bounds,
                                 overrides=overrides)

    columns = []
    for name, role in agents:
        rows = []
        if has_archive:
            rows.append(view(f"archive · {role}", [f"+ /world/archive/{name}", f"+ /world/frontier/{name}",
                                                   f"+ /world/exploration/{name}"]))
        rows.append(view(f"policy cells · {role}", [f"+ /world/policy_cells/{name}"]))
        rows.append(view(f"detached · {role}", [f"+ /world/policy_cells/{name}/detached"]))
        columns.append(rrb.Vertical(*rows))
    pictures = rrb.Horizontal(*columns, rrb.TextDocumentView(name="Legend", origin="legend"),
                              column_shares=[1] * len(agents) + [1], name="pictures")

    curves = []
    for name, role in agents:
        # The axes have no titles in rerun: the view's title names them (y, then x: episodes played).
        plots = [rrb.TimeSeriesView(name=f"{what} · {role} · {unit} by episode", origin="metrics",
                                    contents=[f"+ /metrics/{name}/{key}" for key in keys],
                                    plot_legend=counts_legend if len(keys) > 1 else no_legend,
                                    axis_y=counts_axis if what == "cells" else None)
                 for what, (keys, unit) in CURVES.items() if has_archive or "archive_size" not in keys]
        if has_curiosity:  # the mean intrinsic reward per step (the line's name says so)
            plots.append(rrb.TimeSeriesView(name=f"curiosity · {role} · reward by episode", origin="metrics",
                                            contents=[f"+ /metrics/{name}/curiosity"], plot_legend=no_legend))
        curves.append(rrb.Vertical(*plots))
    tabs = [pictures, rrb.Horizontal(*curves, name="curves")]
    if has_archive:
        tabs.append(rrb.Horizontal(*[view(f"whole archive · {role}", [f"+ /world/archive/{name}",
                                                                        f"+ /world/exploration/{name}"], wide)
                                     for name, role in agents], name="whole archive"))
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=active_tab),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # Collapsed to its play bar, so that the views keep the height. Following: the viewer opens on the last
        # picture, where detachment has built up; a file adds nothing once loaded, so it stands still there
        # (paused, it would open on the first picture, where nothing is detached yet; rerun's blueprint cannot
        # place the time cursor anywhere between: `open_at` is for the inline viewer).
        rrb.TimePanel(timeline="episode", play_state=OPENS, state="collapsed"),
    )
