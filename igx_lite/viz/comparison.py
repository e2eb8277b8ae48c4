"""Two or more arms' episodes side by side in one recording (plumbing: a view of what the game produced).

:func:`write_comparison` takes, for each arm (e.g. MADDPG and Go-Explore (live)), the episodes its trained
agents played from the same resets, and writes one ``.rrd`` file in which the arms play at once:

* ``<arm>/world/...``: each arm's arena, laid out as in :mod:`igx_lite.viz.recording` (agents, landmarks,
  view rings, trails), one view per arm, side by side, every view bounded to the arena plus a margin;
* ``<arm>/rewards/...``, ``<arm>/episode/return/...``: each arm's rewards and returns, as there (logged, for
  hovering and queries; the layout shows the catches instead);
* ``catches/so_far/<arm>``: the catches of the episode up to each frame, one line per arm, in the arm's
  colour (:func:`igx_lite.viz.palette.label_colors`: its method's); ``catches/per_episode/<arm>``: one point per episode;
* when an agent leaves the arena's view, a small zoomed-out view per arm, beside the plots, bounded to every
  agent of every frame.

``<arm>`` is the arm's label in lower case (:func:`arm_root`: "Go-Explore (live)" -> ``go_explore_live``).

Episode k of every arm starts on the same frame of the ``global_step`` timeline, so that pausing anywhere
shows the arms at the same step of the same episode. A catch is a predator-prey contact on one step
(:func:`igx_lite.evaluate.role_returns`: predator 0's return counts them all, 10 each).
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from igx_lite.env import CATCH_REWARD, Scene
from igx_lite.rollout import EpisodeTrace
from igx_lite.viz.palette import label_colors
from igx_lite.viz.episode_layout import VIEW_BOUNDS_HALF, unlabelled, view_half
from igx_lite.viz.recording import episode_times, log_episode, log_scene, role_names, series_keys_of, write_recording
from igx_lite.viz.recording_checks import check_traces
from igx_lite.viz.recording_layers import rgb8


def arm_root(label: str) -> str:
    """The entity prefix of an arm: its label in lower case, runs of other characters as one ``_``
    ("Go-Explore (live)" -> ``go_explore_live/``)."""
    slug = re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")
    if not slug:
        raise ValueError(f"the arm label {label!r} holds no letter or digit to name its entities by")
    return slug + "/"


def check_arms(scene: Scene, arms: Mapping[str, Sequence[EpisodeTrace]]) -> dict[str, list[EpisodeTrace]]:
    """The arms as lists, after checking that there are at least two, with distinct entity prefixes, each
    with the same number of episodes, episode k of each from the same reset seed."""
    arms = {label: list(traces) for label, traces in arms.items()}
    if len(arms) < 2:
        raise ValueError(f"a comparison needs at least two arms; got {len(arms)}: {list(arms)}")
    roots = [arm_root(label) for label in arms]
    if len(set(roots)) < len(roots):
        raise ValueError(f"the arm labels {list(arms)} name the same entities ({roots}): make them differ in a "
                         "letter or digit")
    for label, traces in arms.items():
        try:
            check_traces(scene, traces)
        except ValueError as err:
            raise ValueError(f"arm {label!r}: {err}") from None
        if any(t.seed is None for t in traces):
            raise ValueError(f"arm {label!r} has an episode without a reset seed (seed=None): a comparison shows the "
                             "arms from the same resets, so every episode needs one (play_episode(game, policy, seed))")
    counts = {label: len(traces) for label, traces in arms.items()}
    if len(set(counts.values())) > 1:
        raise ValueError(f"the arms hold different numbers of episodes, {counts}; a comparison plays episode k of "
                         "every arm at once, so each needs the same number")
    seeds = {label: [t.seed for t in traces] for label, traces in arms.items()}
    first = next(iter(seeds.values()))
    for label, s in seeds.items():
        if s != first:
            k = next(i for i, (a, b) in enumerate(zip(first, s)) if a != b)
            raise ValueError(f"episode {k} starts from reset seed {first[k]} in {next(iter(seeds))!r} but {s[k]} in "
                             f"{label!r}: a comparison shows the arms from the same resets")
    return arms


def comparison_blueprint(labels: Sequence[str], half: float = VIEW_BOUNDS_HALF, scene: Scene | None = None) -> rrb.Blueprint:
    """The layout: one arena per arm across the top, each filling its view (``[-VIEW_BOUNDS_HALF,
    VIEW_BOUNDS_HALF]^2``); below them the catches so far in the episode and the catches per episode, every
    arm in one plot of each, and, when an agent leaves those bounds, a zoomed-out view per arm
    (``[-half, half]^2``), the agents' name labels hidden there (``scene``: whose), where they would overlap
    in a smudge. Side panels collapsed, the time panel to its play bar, paused at the start."""
    arena = [-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF]
    corner = rrb.PlotLegend(corner="LeftTop")
    arenas = [rrb.Spatial2DView(name=f"{label} · arena, +y up", origin=f"{arm_root(label)}world",
                                visual_bounds=rrb.VisualBounds2D(x_range=arena, y_range=arena)) for label in labels]
    below = [
        rrb.TimeSeriesView(name="catches so far · this episode, every arm", origin="catches/so_far", plot_legend=corner),
        rrb.TimeSeriesView(name="catches · one point per episode, every arm", origin="catches/per_episode",
                           plot_legend=corner),
    ]
    if half > VIEW_BOUNDS_HALF:  # someone left the arena's view: show where they went
        every = [-half, half]
        below += [rrb.Spatial2DView(name=f"{label} · zoomed out, every frame", origin=f"{arm_root(label)}world",
                                    visual_bounds=rrb.VisualBounds2D(x_range=every, y_range=every),
                                    overrides=unlabelled(scene, arm_root(label)) if scene is not None else None)
                  for label in labels]
    return rrb.Blueprint(
        rrb.Vertical(rrb.Horizontal(*arenas), rrb.Horizontal(*below), row_shares=[3, 1]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # Collapsed to its play bar, so that the arenas keep the height; press play (or Space) to watch.
        rrb.TimePanel(timeline="global_step", play_state="paused", state="collapsed"),
    )


def write_comparison(path: str | os.PathLike, scene: Scene, arms: Mapping[str, Sequence[EpisodeTrace]], *,
                     app_id: str = "igx_lite", recording_id: str | None = None) -> Path:
    """Write each arm's episodes (``arms``: label -> traces, episode k of each from the same reset) to the
    ``.rrd`` file ``path``, side by side on one timeline, with :func:`comparison_blueprint` stored in it.

    Episode k of every arm starts on the same ``global_step``: after the longest episode k - 1 of any arm.
    The file appears under its name only once complete, as :func:`igx_lite.viz.recording.write_episodes`'s.
    Returns ``path`` as a Path.
    """
    arms = check_arms(scene, arms)
    lengths = np.max([[t.length for t in traces] for traces in arms.values()], axis=0)  # (episodes,)
    starts = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])  # T + 1 frames each, as write_episodes
    half = max(view_half(traces, scene.n_agents) for traces in arms.values())
    colors = label_colors(arms)

    def log(rec: rr.RecordingStream) -> None:
        for label, traces in arms.items():
            root = arm_root(label)
            log_scene(rec, scene, series_keys_of(traces), root)  # (each arm logs the same legend at the root)
            log_catches_style(rec, label, colors[label])
            for episode, (trace, start) in enumerate(zip(traces, starts)):
                log_episode(rec, scene, trace, int(start), episode, root)
                log_catches(rec, label, trace, int(start), episode)

    return write_recording(path, comparison_blueprint(list(arms), half, scene), log, app_id=app_id,
                           recording_id=recording_id)


def log_catches_style(rec: rr.RecordingStream, label: str, color) -> None:
    """The arm's line and points, in ``color`` (RGB floats in [0, 1]), named by its label (static)."""
    name, color = arm_root(label).rstrip("/"), rgb8(color)
    rec.log(f"catches/so_far/{name}", rr.SeriesLines(colors=color, names=label, widths=2.0), static=True)
    rec.log(f"catches/per_episode/{name}", rr.SeriesPoints(colors=color, names=label, markers="circle",
                                                          marker_sizes=5.0), static=True)


def log_catches(rec: rr.RecordingStream, label: str, trace: EpisodeTrace, start: int, episode: int) -> None:
    """The episode's catches: so far, at frames 0..T (0 at the reset), and in all, at its last frame."""
    name = arm_root(label).rstrip("/")
    catches = trace.rewards[:, 0] / CATCH_REWARD  # (T,): predator 0 gets CATCH_REWARD per contact, shared
    so_far = np.concatenate([[0.0], np.cumsum(catches)])  # (T + 1,)
    frames = np.arange(trace.length + 1)
    rec.send_columns(f"catches/so_far/{name}", indexes=episode_times(start, episode, frames),
                     columns=rr.Scalars.columns(scalars=so_far))
    rec.send_columns(f"catches/per_episode/{name}", indexes=episode_times(start, episode, frames[-1:]),
                     columns=rr.Scalars.columns(scalars=so_far[-1:]))


def out_of_view(path: str | os.PathLike, scene: Scene) -> dict[str, dict[str, float]]:
    """Read a comparison recording back: for each arm (by its entity prefix) and each agent (by role), the share of
    its frames in which it is beyond the arena's view (``|x|`` or ``|y|`` above VIEW_BOUNDS_HALF)."""
    from rerun.chunk import RrdReader

    frames: dict[str, list[np.ndarray]] = {}
    for chunk in RrdReader(Path(path)).stream():
        parts = chunk.entity_path.strip("/").split("/")  # <arm>, world, agents, <name>
        if chunk.is_static or len(parts) != 4 or parts[1:3] != ["world", "agents"]:
            continue
        rows = chunk.to_record_batch().column("Points2D:positions").to_pylist()
        frames.setdefault(chunk.entity_path, []).append(np.array([r[0] for r in rows]))
    roles = dict(zip(scene.names, role_names(scene)))
    shares: dict[str, dict[str, float]] = {}
    for entity, parts in sorted(frames.items()):
        arm, _, _, name = entity.strip("/").split("/")
        xy = np.concatenate(parts)
        shares.setdefault(arm, {})[roles[name]] = float((np.abs(xy).max(axis=1) > VIEW_BOUNDS_HALF).mean())
    return shares
