"""Layers drawn over the arena in a recording: coloured grids, paths and series (plumbing).

* :class:`GridLayer`: values on grid cells, e.g. a curiosity map or Go-Explore's archive;
* :class:`PathLayer`: a path per agent, e.g. an exploration phase, its own segment;
* :class:`SeriesLayer`: one time series, e.g. an agent's detachment at every evaluation;
* :class:`TextLayer`: a Markdown document, e.g. a legend.

Hand them to :func:`igx_lite.viz.recording.write_episodes` as ``layers=[...]``. Every layer
sits on the ``global_step`` timeline, and on ``episode`` where it names one; none
relies on rerun's automatic ``log_time``. Positions are stored with y negated, as
everything in the arena (see :func:`view_xy`): rerun's 2D views put +y down.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from igx_lite.env import Scene

PATH_LINE = 0.008
"""Half-width of a path's line, in arena units (as the recording's trails)."""
LAYER_DRAW_ORDER = -10.0
"""Grid cells are drawn under the arena's outline and the agents."""

# Class ids of the recordings' annotation context: hover an entity to read its class.
PREDATOR, PREY, LANDMARK = 1, 2, 3
ARCHIVE_CELL, FRONTIER_CELL, POLICY_CELL, DETACHED_CELL, CURIOSITY_CELL = 10, 11, 12, 13, 14
CELL_CLASSES = (
    (ARCHIVE_CELL, "archive cell", (0.13, 0.57, 0.55)),
    (FRONTIER_CELL, "frontier cell: new in the archive", (0.0, 0.85, 1.0)),
    (POLICY_CELL, "policy cell: visited by the policy", (0.5, 0.5, 0.45)),
    (DETACHED_CELL, "detached cell: visited, not in the recent window", (1.0, 0.35, 0.0)),
    (CURIOSITY_CELL, "curiosity map cell", (0.13, 0.57, 0.55)),
)
"""The annotation context's classes of grid cells: (class id, label, colour)."""


def rgb8(colors: np.ndarray) -> np.ndarray:
    """Colours as floats in [0, 1] -> uint8 in 0..255, as rerun stores them."""
    return np.round(np.clip(np.asarray(colors, dtype=np.float64), 0.0, 1.0) * 255).astype(np.uint8)


def view_xy(xy: np.ndarray) -> np.ndarray:
    """Game coordinates (..., 2) -> the recording's: y negated, so that +y is up in rerun's 2D views."""
    return np.asarray(xy, dtype=np.float64) * np.array([1.0, -1.0])


@dataclass(frozen=True)
class GridLayer:
    """Values on grid cells, drawn as coloured squares at ``world/<path>`` from ``global_step`` on.

    ``centers`` (N, 2) cell centres in arena units (game coordinates), ``values`` (N,),
    ``cell`` the cell's side. Colours run through ``colormap`` (a matplotlib name) from
    ``vmin`` (default the smallest value) to ``vmax`` (default the largest); pass both to
    keep one scale over a whole recording; ``scale="log"`` places a value ``v`` at
    ``log(1 + v - vmin) / log(1 + vmax - vmin)`` of the map (values bunched near ``vmin`` spread out).
    ``color`` (RGB floats in [0, 1]) paints every cell alike instead. ``episode`` places the
    layer on the ``episode`` timeline too; ``class_id`` names it in the annotation context.
    ``disc``: each cell's disc radius, as a share of ``cell`` (0.5: discs touch). An empty
    layer (N = 0) clears the previous one.
    """

    path: str
    global_step: int
    centers: np.ndarray
    values: np.ndarray
    cell: float
    vmin: float | None = None
    vmax: float | None = None
    colormap: str = "viridis"
    color: tuple[float, float, float] | None = None
    episode: int | None = None
    class_id: int | None = None
    scale: str = "linear"
    disc: float = 0.5


@dataclass(frozen=True)
class PathLayer:
    """A path per agent, drawn at ``world/<path>/<agent>`` from ``global_step`` until the next one.

    ``points`` (n, n_agents, 2): e.g. an exploration phase, its own segment of the trajectory.
    """

    path: str
    global_step: int
    points: np.ndarray
    episode: int | None = None


@dataclass(frozen=True)
class SeriesLayer:
    """One time series at ``<path>``: ``values[k]`` at ``global_steps[k]`` (and ``episodes[k]``).

    ``name`` and ``color`` (RGB floats in [0, 1]) style its line and its legend entry.
    """

    path: str
    global_steps: np.ndarray
    values: np.ndarray
    name: str
    color: tuple[float, float, float]
    episodes: np.ndarray | None = None


@dataclass(frozen=True)
class TextLayer:
    """A static Markdown document at ``<path>``, e.g. a legend shown beside the views."""

    path: str
    markdown: str


def _indexes(global_steps, episodes) -> list[rr.TimeColumn]:
    steps = np.atleast_1d(np.asarray(global_steps, dtype=np.int64))
    indexes = [rr.TimeColumn("global_step", sequence=steps)]
    if episodes is not None:
        indexes.append(rr.TimeColumn("episode", sequence=np.atleast_1d(np.asarray(episodes, dtype=np.int64))))
    return indexes


def log_layers(rec: rr.RecordingStream, scene: Scene, layers, colors: np.ndarray) -> None:
    """Every layer; each entity's style (static) once, at its first layer. ``colors``: the agents' (A, 3) uint8."""
    styled = set()
    for layer in layers:
        style = layer.path not in styled
        styled.add(layer.path)
        if isinstance(layer, PathLayer):
            log_path(rec, scene, layer, colors, style)
        elif isinstance(layer, SeriesLayer):
            log_series(rec, layer, style)
        elif isinstance(layer, TextLayer):
            log_text(rec, layer)
        else:
            log_layer(rec, layer, style)


def log_path(rec: rr.RecordingStream, scene: Scene, layer: PathLayer, colors: np.ndarray, style: bool = True) -> None:
    """Each agent's path, one strip; ``colors`` (n_agents, 3) uint8, the agents' colours."""
    for i, name in enumerate(scene.names[: scene.n_agents]):
        entity = f"world/{layer.path}/{name}"
        if style:
            rec.log(entity, rr.LineStrips2D.from_fields(colors=colors[i], radii=PATH_LINE), static=True)
        columns = rr.LineStrips2D.columns(strips=[view_xy(layer.points[:, i])])
        rec.send_columns(entity, indexes=_indexes(layer.global_step, layer.episode), columns=columns)


def layer_colors(layer: GridLayer) -> np.ndarray:
    """(N, 3) uint8: the cells' colours, one colour or the colormap over [vmin, vmax]."""
    values = np.asarray(layer.values, dtype=float)
    if layer.color is not None:
        return np.tile(rgb8(layer.color), (len(values), 1))
    if len(values) == 0:
        return np.zeros((0, 3), np.uint8)
    from matplotlib import colormaps

    lo = np.nanmin(values) if layer.vmin is None else layer.vmin
    hi = np.nanmax(values) if layer.vmax is None else layer.vmax
    if layer.scale == "log":
        scaled = np.clip(np.log1p(np.maximum(values - lo, 0)) / np.log1p(hi - lo if hi > lo else 1.0), 0, 1)
    elif layer.scale == "linear":
        scaled = np.clip((values - lo) / (hi - lo if hi > lo else 1.0), 0, 1)
    else:
        raise ValueError(f"scale = {layer.scale!r} is not allowed: expected 'linear' or 'log'")
    return rgb8(colormaps[layer.colormap](scaled)[:, :3])


def log_layer(rec: rr.RecordingStream, layer: GridLayer, style: bool = True) -> None:
    """A grid layer, as discs (one per cell); hover a disc to read its value and class."""
    entity = f"world/{layer.path}"
    if style:
        rec.log(entity, rr.Points2D.from_fields(radii=layer.disc * layer.cell, draw_order=LAYER_DRAW_ORDER,
                                                show_labels=False, class_ids=layer.class_id), static=True)
    centers = np.asarray(layer.centers, dtype=float).reshape(-1, 2)
    n = [len(centers)]
    points = rr.Points2D.columns(positions=view_xy(centers), colors=layer_colors(layer)).partition(n)
    values = rr.AnyValues.columns(value=np.asarray(layer.values, dtype=float)).partition(n)  # shown on hover
    rec.send_columns(entity, indexes=_indexes(layer.global_step, layer.episode), columns=[*points, *values])


def log_series(rec: rr.RecordingStream, layer: SeriesLayer, style: bool = True) -> None:
    if style:
        rec.log(layer.path, rr.SeriesLines(colors=rgb8(layer.color), names=layer.name), static=True)
    columns = rr.Scalars.columns(scalars=np.asarray(layer.values, dtype=float))
    rec.send_columns(layer.path, indexes=_indexes(layer.global_steps, layer.episodes), columns=columns)


def log_text(rec: rr.RecordingStream, layer: TextLayer) -> None:
    rec.log(layer.path, rr.TextDocument(layer.markdown, media_type=rr.MediaType.MARKDOWN), static=True)
