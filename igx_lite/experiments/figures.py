"""Figures the notebooks and ``reproduce`` share (matplotlib; colours from :mod:`igx_lite.viz.palette`,
bands from :func:`igx_lite.experiments.statistics.curve_band`)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from igx_lite.env import GameState, Scene
from igx_lite.experiments.statistics import curve_band
from igx_lite.viz.palette import agent_colors, method_color, role_names


def draw_world(ax, scene: Scene, state: GameState, highlight: int | None = None) -> None:
    """Entities as circles of their true radius and colour; the arena's square; optionally one
    agent's view circle."""
    for j, (p, r, c) in enumerate(zip(state.pos, scene.radii, scene.colors)):
        ax.add_patch(plt.Circle(p, r, color=c, ec="black", lw=0.8 if j == highlight else 0.3, zorder=3))
    if highlight is not None and scene.view_radius is not None:
        ax.add_patch(plt.Circle(state.pos[highlight], scene.view_radius, fill=False, ls="--", color="white", zorder=3))
    ax.add_patch(plt.Rectangle((-1, -1), 2, 2, fill=False, color="white", lw=0.8, zorder=2))


def plot_curiosity_maps(maps: dict, scene: Scene, state: GameState, vmax: float | None = None):
    """One panel per map (title -> :class:`~igx_lite.viz.curiosity_maps.CuriosityMap`), on a shared colour scale."""
    vmax = vmax if vmax is not None else max(float(np.max(m.values)) for m in maps.values())
    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 3.8), squeeze=False)
    for ax, (title, m) in zip(axes[0], maps.items()):
        half = m.cell / 2
        image = ax.imshow(m.values, origin="lower", cmap="viridis", vmin=0, vmax=vmax,
                          extent=(m.xs[0] - half, m.xs[-1] + half, m.ys[0] - half, m.ys[-1] + half))
        draw_world(ax, scene, state, highlight=m.agent)
        ax.set(title=title, xlabel="x", ylabel="y", aspect="equal")
    agents = sorted({scene.names[m.agent] for m in maps.values()})
    fig.colorbar(image, ax=axes[0].tolist(), label=f"intrinsic reward of {', '.join(agents)} (mean over actions)")
    return fig


SMOOTH_POINTS = 5
"""Learning curves are smoothed with a moving mean over this many evaluations (centred, shrinking at the ends)."""


def smooth(values: np.ndarray, points: int = SMOOTH_POINTS) -> np.ndarray:
    """A centred moving mean along the last axis; near the ends the window holds fewer points."""
    values = np.asarray(values, dtype=float)
    n, half = values.shape[-1], points // 2
    lo = np.clip(np.arange(n) - half, 0, n)  # each point's window: [lo, hi)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    sums = np.concatenate([np.zeros(values.shape[:-1] + (1,)), np.cumsum(values, axis=-1)], axis=-1)
    return (sums[..., hi] - sums[..., lo]) / (hi - lo)


def _curve(runs: list[list[dict]], key) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Episodes, and a metric (``key``: a column, or a function of a row) smoothed over evaluations:
    its mean over seeds and a 95% bootstrap interval of that mean."""
    get = key if callable(key) else (lambda r: r[key])
    n = min(len(r) for r in runs)
    episodes = np.array([r["episode"] for r in runs[0][:n]])
    values = smooth(np.array([[get(row) for row in r[:n]] for r in runs]))  # (seeds, rows)
    return (episodes, *curve_band(values))


def _prey(row):
    return np.mean([v for k, v in row.items() if k.startswith("eval_return_agent")])


def _predator(row):
    return np.mean([v for k, v in row.items() if k.startswith("eval_return_adversary")])


BAND = f"line: mean over seeds, band: 95% bootstrap interval of the mean; smoothed over {SMOOTH_POINTS} evaluations"


def plot_experiment(experiment, runs_by_label: dict):
    """Evaluation returns of the prey and of a predator over training, one colour per method (igx_lite.viz.palette)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for label, runs in runs_by_label.items():
        color = method_color(label)
        for ax, key in zip(axes, (_prey, _predator)):
            x, m, lo, hi = _curve(runs, key)
            ax.plot(x, m, color=color, label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(x, lo, hi, color=color, alpha=0.2, lw=0)
    axes[0].set(title="prey", xlabel="training episode", ylabel="greedy evaluation return")
    axes[1].set(title="predator (each)", xlabel="training episode", ylabel="greedy evaluation return")
    axes[0].set_yscale("symlog", linthresh=10)
    axes[1].legend(fontsize=8)
    fig.suptitle(f"{experiment.name}: greedy evaluations during training\n{BAND}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_intrinsic(experiment, runs_by_label: dict):
    """Each agent's mean intrinsic reward over training (the paper's figure), for the methods that have one;
    agents in their colours of igx_lite.viz.palette."""
    labels = [lb for lb, runs in runs_by_label.items() if "intrinsic_reward_agent_0" in runs[0][0]]
    if not labels:
        return None
    agents = [k[len("intrinsic_reward_"):] for k in runs_by_label[labels[0]][0][0] if k.startswith("intrinsic_reward_")]
    n_predators = sum(a.startswith("adversary") for a in agents)
    colors, roles = agent_colors(n_predators, len(agents)), role_names(n_predators, len(agents))
    fig, axes = plt.subplots(1, len(labels), figsize=(4.5 * len(labels), 3.8), squeeze=False, sharey=True)
    for ax, label in zip(axes[0], labels):
        for agent, color, role in zip(agents, colors, roles):
            runs = [[r for r in run if not np.isnan(r[f"intrinsic_reward_{agent}"])] for run in runs_by_label[label]]
            if min(len(r) for r in runs) == 0:
                continue  # no learning step yet (a smoke run)
            x, m, lo, hi = _curve(runs, f"intrinsic_reward_{agent}")
            ax.plot(x, m, color=color, label=role)
            ax.fill_between(x, lo, hi, color=color, alpha=0.15, lw=0)
            if np.all(m > 0):
                ax.set_yscale("log")
        ax.set(title=label, xlabel="training episode")
    axes[0][0].set_ylabel("mean intrinsic reward per transition")
    if axes[0][-1].get_legend_handles_labels()[0]:
        axes[0][-1].legend(fontsize=8)
    fig.suptitle(f"{experiment.name}: curiosity during training\n{BAND}", fontsize=10)
    fig.tight_layout()
    return fig
