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
    agents = sorted({scene.names[m.agent] for m in maps.values()})
    fig.colorbar(image, ax=axes[0].tolist(), label=f"intrinsic reward of {', '.join(agents)} (mean over actions)")
    return fig


def _curve(runs: list[list[dict]], key) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Episodes, and the mean, min and max over seeds of a metric (``key``: a column, or a function of a row)."""
    get = key if callable(key) else (lambda r: r[key])
    n = min(len(r) for r in runs)
    episodes = np.array([r["episode"] for r in runs[0][:n]])
    values = np.array([[get(row) for row in r[:n]] for r in runs])  # (seeds, rows)
    return episodes, values.mean(axis=0), values.min(axis=0), values.max(axis=0)


def _prey(row):
    return np.mean([v for k, v in row.items() if k.startswith("eval_return_agent")])


def _predator(row):
    return np.mean([v for k, v in row.items() if k.startswith("eval_return_adversary")])


def plot_experiment(experiment, runs_by_label: dict):
    """Evaluation returns of the prey and of a predator over training: mean, and min-max over seeds."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    for label, runs in runs_by_label.items():
        for ax, key in zip(axes, (_prey, _predator)):
            x, m, lo, hi = _curve(runs, key)
            line, = ax.plot(x, m, label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2)
    axes[0].set(title="prey", xlabel="training episode", ylabel="greedy evaluation return")
    axes[1].set(title="predator (each)", xlabel="training episode")
    axes[0].set_yscale("symlog", linthresh=10)
    axes[1].legend(fontsize=8)
    fig.suptitle(f"{experiment.name}: greedy evaluations during training; line: mean, band: min-max over seeds")
    fig.tight_layout()
    return fig


def plot_intrinsic(experiment, runs_by_label: dict):
    """Each agent's mean intrinsic reward over training (the paper's figure), for the methods that have one."""
    labels = [lb for lb, runs in runs_by_label.items() if "intrinsic_reward_agent_0" in runs[0][0]]
    if not labels:
        return None
    agents = [k[len("intrinsic_reward_"):] for k in runs_by_label[labels[0]][0][0] if k.startswith("intrinsic_reward_")]
    fig, axes = plt.subplots(1, len(labels), figsize=(4.5 * len(labels), 3.4), squeeze=False, sharey=True)
    for ax, label in zip(axes[0], labels):
        for agent in agents:
            runs = [[r for r in run if not np.isnan(r[f"intrinsic_reward_{agent}"])] for run in runs_by_label[label]]
            if min(len(r) for r in runs) == 0:
                continue  # no learning step yet (a smoke run)
            x, m, lo, hi = _curve(runs, f"intrinsic_reward_{agent}")
            line, = ax.plot(x, m, label=agent)
            ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15)
            if np.all(m > 0):
                ax.set_yscale("log")
        ax.set(title=label, xlabel="training episode")
    axes[0][0].set_ylabel("mean intrinsic reward per transition (band: min-max over seeds)")
    if axes[0][-1].get_legend_handles_labels()[0]:
        axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    return fig
