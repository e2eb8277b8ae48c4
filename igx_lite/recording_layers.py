"""Layers drawn over the arena in a recording: coloured grids and paths (plumbing).

* :class:`GridLayer`: values on grid cells, e.g. a curiosity map or Go-Explore's archive;
* :class:`PathLayer`: a path per agent, e.g. an exploration phase, its own segment.

Hand them to :func:`igx_lite.recording.write_episodes` as ``layers=[...]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

from igx_lite.env import Scene

PATH_LINE = 0.008
"""Half-width of a path's line, in arena units (as the recording's trails)."""


def rgb8(colors: np.ndarray) -> np.ndarray:
    """Colours as floats in [0, 1] -> uint8 in 0..255, as rerun stores them."""
    return np.round(np.clip(np.asarray(colors, dtype=np.float64), 0.0, 1.0) * 255).astype(np.uint8)


@dataclass(frozen=True)
class GridLayer:
    """Values on grid cells, drawn as coloured squares at ``world/<path>`` from ``global_step`` on.

    ``centers`` (N, 2) cell centres in arena units, ``values`` (N,), ``cell`` the cell's side.
    Colours run from dark (``vmin``, default the smallest value) to bright (``vmax``).
    """


    path: str
    global_step: int
    centers: np.ndarray
    values: np.ndarray
    cell: float
    vmin: float | None = None
    vmax: float | None = None


@dataclass(frozen=True)
class PathLayer:
    """A path per agent, drawn at ``world/<path>/<agent>`` from ``global_step`` until the next one.

    ``points`` (n, n_agents, 2): e.g. an exploration phase, its own segment of the trajectory.
    """

    path: str
    global_step: int
    points: np.ndarray


def log_path(rec: rr.RecordingStream, scene: Scene, layer: PathLayer) -> None:
    colors = rgb8(scene.colors[: scene.n_agents])
    rec.set_time("global_step", sequence=int(layer.global_step))
    for i, name in enumerate(scene.names[: scene.n_agents]):
        rec.log(f"world/{layer.path}/{name}", rr.LineStrips2D([layer.points[:, i]], colors=colors[i], radii=PATH_LINE))
    rec.reset_time()


def log_layer(rec: rr.RecordingStream, layer: GridLayer) -> None:
    """A grid layer, as discs (one per cell) coloured with matplotlib's viridis map."""
    from matplotlib import colormaps

    values = np.asarray(layer.values, dtype=float)
    lo = np.nanmin(values) if layer.vmin is None else layer.vmin
    hi = np.nanmax(values) if layer.vmax is None else layer.vmax
    scaled = np.clip((values - lo) / (hi - lo if hi > lo else 1.0), 0, 1)
    colors = (colormaps["viridis"](scaled)[:, :3] * 255).astype(np.uint8)
    rec.set_time("global_step", sequence=int(layer.global_step))
    rec.log(f"world/{layer.path}",
            rr.Points2D(layer.centers, radii=layer.cell / 2, colors=colors, draw_order=-10.0),
            rr.AnyValues(value=values))  # hover a disc to read its value
    rec.reset_time()
