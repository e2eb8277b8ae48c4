"""The layout an episode recording opens with (plumbing: where the views of :mod:`igx_lite.viz.recording` sit).

:func:`blueprint` is made for a first look at 1500 x 900 in a browser: the arena on the left, filling its view; on
the right a zoomed-out view of every agent of every frame beside the notes, and the reward plots two by two, each
tall enough to read (``tests/test_recording.py`` works their sizes out from the stored layout). Rerun's views have
no axis titles and their legend boxes cover what they sit on: the titles say what each plot draws, in whose colour.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from igx_lite.env import Scene
from igx_lite.rollout import EpisodeTrace
from igx_lite.viz.palette import PREDATOR_COLOR_NAMES

VIEW_BOUNDS_HALF = 1.5
"""The 2D view opens on at least [-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF]^2, wider if an agent goes further."""
VIEW_MARGIN = 1.05
"""The bounds reach this factor beyond the furthest agent."""
PLOT_MARGIN = 0.12
"""A plot's y range reaches this share of its values' span beyond them (points at +10 not cut at the edge)."""
TIME_MARGIN = 0.08
"""A plot's x range reaches this share of the recording's frames beyond them (the last tick's label not cut)."""


def view_half(traces: Sequence[EpisodeTrace], n_agents: int) -> float:
    """Half-side of a square view around the origin that holds every agent at every frame."""
    furthest = max(float(np.abs(t.positions[:, :n_agents]).max()) for t in traces)
    return max(VIEW_BOUNDS_HALF, VIEW_MARGIN * furthest)


def unlabelled(scene: Scene, root: str = "") -> dict:
    """A view's overrides that hide the agents' name labels: in a zoomed-out view the agents are a few pixels
    apart and their labels a smudge. An override, not a view default: each agent's own style asks for its label
    (:func:`igx_lite.viz.recording.log_scene`), and an entity's own value wins over a view's default."""
    return {f"{root}world/agents/{name}": [rr.Points2D.from_fields(show_labels=False)]
            for name in scene.names[: scene.n_agents]}


def shared_predator_rewards(scene: Scene, traces: Sequence[EpisodeTrace]) -> bool:
    """Whether every predator got the same extrinsic reward at every step (the game shares +10 per catch):
    then their lines would lie on one another, and one line stands for all."""
    P = scene.n_predators
    return P > 1 and all(np.array_equal(t.rewards[:, :P], np.repeat(t.rewards[:, :1], P, axis=1)) for t in traces)


def value_range(values: Sequence[np.ndarray]) -> tuple[float, float]:
    """A plot's y range that holds ``values`` and 0 with a margin of PLOT_MARGIN of the span above and below: a
    point at +10 sits inside the plot, not on its edge (all zero: -1 to 1)."""
    flat = np.concatenate([np.ravel(v) for v in values]) if values else np.zeros(1)
    lo, hi = float(min(0.0, np.nanmin(flat))), float(max(0.0, np.nanmax(flat)))
    span = hi - lo if hi > lo else 1.0 / PLOT_MARGIN
    return lo - PLOT_MARGIN * span, hi + PLOT_MARGIN * span


def time_range(traces: Sequence[EpisodeTrace]) -> rrb.TimeAxis:
    """The plots' x axis: every frame of episodes that follow one another, with a margin of TIME_MARGIN of
    them at each end, so that the first and last ticks' labels are not cut at the plot's edges."""
    last = sum(t.length + 1 for t in traces) - 1
    margin = max(1, round(TIME_MARGIN * last))
    return rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seq=-margin),
                                                 end=rrb.TimeRangeBoundary.absolute(seq=last + margin)))


def blueprint(scene: Scene, series_keys: Sequence[str] = ("extrinsic",), half: float = VIEW_BOUNDS_HALF,
              traces: Sequence[EpisodeTrace] = ()) -> rrb.Blueprint:
    """The default layout, made for a first look at 1500 x 900: on the left the arena filling its view
    (``[-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF]^2``); on the right, on top, a small zoomed-out view that holds every
    agent of every frame (``[-half, half]^2``, no name labels) beside the notes (``about``: which episode shows, what
    the rings and lines are), and under them, two by two, the rewards per role (one line for the predators when
    they share them), a plot per extra reward (e.g. intrinsic) and the returns, one point per episode. The plots
    carry no legend box (it covered the first episode): their titles and the notes name the lines by colour; each
    y range holds its values with a margin (``traces``). Titles put the distinguishing word first; the side
    panels start collapsed, the time panel to its play bar, the timeline paused at its start."""
    agents = scene.names[: scene.n_agents]
    predators, prey = agents[: scene.n_predators], agents[scene.n_predators :]
    arena, every = [-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF], [-half, half]
    extras = [key for key in series_keys if key != "extrinsic"]
    P, shared = scene.n_predators, shared_predator_rewards(scene, traces)
    no_legend = rrb.PlotLegend(visible=False)  # a legend box covers the first episode; the titles name the lines

    x = time_range(traces) if traces else None

    def plot(name: str, contents, values, origin: str = "rewards") -> rrb.TimeSeriesView:
        y = rrb.ScalarAxis(range=value_range(values)) if traces else None
        return rrb.TimeSeriesView(name=name, origin=origin, contents=contents, plot_legend=no_legend, axis_y=y,
                                  axis_x=x)

    colours = ", ".join(PREDATOR_COLOR_NAMES[k % len(PREDATOR_COLOR_NAMES)] for k in range(len(predators)))
    plots = [
        # One plot per role: predators share +10 per catch, the prey's rewards are negative, so one axis for
        # both would flatten both.
        plot(f"rewards · predators (shared, {len(predators)} alike: one line)" if shared
             else f"rewards · predators ({colours})",
             [f"+ /rewards/{name}/extrinsic" for name in (predators[:1] if shared else predators)],
             [t.rewards[:, :P] for t in traces]),
        plot("rewards · prey (green)", [f"+ /rewards/{name}/extrinsic" for name in prey], [t.rewards[:, P:] for t in traces]),
        *[plot(f"{key} rewards · every agent (arena colours)", [f"+ /rewards/{name}/{key}" for name in agents],
               [t.extras[key] for t in traces if key in t.extras]) for key in extras],
        plot("returns · one point per episode", [f"+ /episode/return/{name}" for name in
                                                 (predators[:1] if shared else predators) + prey],
             [t.returns for t in traces], origin="episode/return"),
    ]
    zoomed = rrb.Spatial2DView(name="zoomed out · every frame", origin="world", overrides=unlabelled(scene),
                               visual_bounds=rrb.VisualBounds2D(x_range=every, y_range=every))
    return rrb.Blueprint(
        rrb.Horizontal(
            # The arena about as wide as it is tall, so that it fills its view.
            rrb.Spatial2DView(name=f"arena · +y up, {len(predators)} predators, {len(prey)} prey", origin="world",
                              visual_bounds=rrb.VisualBounds2D(x_range=arena, y_range=arena)),
            rrb.Vertical(
                rrb.Horizontal(zoomed, rrb.TextDocumentView(name="about · this episode", origin="about")),
                rrb.Grid(*plots, grid_columns=2),
                row_shares=[1, 2],
            ),
            column_shares=[2, 3],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # Collapsed to its play bar: expanded, it took a fifth of the height to list entity names (adversary_0/)
        # that the screen calls otherwise. Press play (or Space) to watch.
        rrb.TimePanel(timeline="global_step", play_state="paused", state="collapsed"),
    )
