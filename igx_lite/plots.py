"""Figures the notebooks share (plumbing: matplotlib only, nothing computed here)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from igx_lite.env import GameState, Scene


def draw_world(ax, scene: Scene, state: GameState, highlight: int | None = None) -> None:
    """Entities as circles of their true radius and colour; the arena's square; optionally one
    agent's view circle."""
    for j, (p, r, c) in enumerate(zip(state.pos, scene.radii, scene.colors)):
        ax.add_patch(plt.Circle(p, r, color=c, ec="black", lw=0.8 if j == highlight else 0.3, zorder=3))
    if highlight is not None and scene.view_radius is not None:
        ax.add_patch(plt.Circle(state.pos[highlight], scene.view_radius, fill=False, ls="--", color="white", zorder=3))
    ax.add_patch(plt.Rectangle((-1, -1), 2, 2, fill=False, color="white", lw=0.8, zorder=2))


def plot_curiosity_maps(maps: dict, scene: Scene, state: GameState, vmax: float | None = None):
    """One panel per map (title -> :class:`~igx_lite.curiosity.CuriosityMap`), on a shared colour scale."""
    vmax = vmax if vmax is not None else max(float(np.max(m.values)) for m in maps.values())
    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 3.8), squeeze=False)
    for ax, (title, m) in zip(axes[0], maps.items()):
        half = m.cell / 2
        image = ax.imshow(m.values, origin="lower", cmap="viridis", vmin=0, vmax=vmax,
                          extent=(m.xs[0] - half, m.xs[-1] + half, m.ys[0] - half, m.ys[-1] + half))
        draw_world(ax, scene, state, highlight=m.agent)
        ax.set(title=title, xlabel="x", ylabel="y", aspect="equal")
    fig.colorbar(image, ax=axes[0].tolist(), label=f"intrinsic reward of {scene.names[m.agent]} (mean over actions)")
    return fig
