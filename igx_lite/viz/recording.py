"""Episodes of the game as a rerun recording (plumbing: a view of what the game produced).

:func:`write_episodes` turns :class:`~igx_lite.rollout.EpisodeTrace` objects into
one ``.rrd`` file, with no display and no network, and stores a default layout
(:func:`~igx_lite.viz.episode_layout.blueprint`) in it. Open the file with the ``rerun`` command of the venv::

    .venv/bin/rerun path/to/file.rrd                # the native viewer
    .venv/bin/rerun --serve-web --bind 127.0.0.1 path/to/file.rrd    # the same viewer, in a browser on localhost

What you see (:mod:`igx_lite.viz.episode_layout`): on the left the arena; on the right a zoomed-out view,
the notes on the episode showing, and the rewards.

* ``world/arena``: the square [-1, 1]^2; a prey outside it is punished.
* ``world/landmarks/<name>``: the obstacles, grey circles of their true radius;
  they stand still during an episode and move between episodes.
* ``world/agents/<name>``: predators (each its own colour: red, magenta,
  violet, see :data:`igx_lite.viz.palette.PREDATOR_COLORS`) and prey (green), circles of their true
  radius, one position per frame, labelled by role (``predator 0``, ``prey``).
* ``world/view/<name>``: a faint ring of radius ``view_radius`` around each
  agent: what it can see (absent when the game is fully observable).
* ``world/trails/<name>``: where the agent has been in the last
  :data:`TRAIL_FRAMES` frames of the episode.
* ``rewards/<name>/extrinsic``, and ``rewards/<name>/<key>`` for every key of
  ``EpisodeTrace.extras`` (e.g. ``intrinsic``): each agent's reward per step; each
  key has its own plot, so that intrinsic rewards (about 0.001) are not flattened
  by the +10 of a catch.
* ``episode/return/<name>``: each agent's episode return, one point per episode.
* ``about``: the notes, one document per episode at its frame 0 (:func:`about_text`): which episode of how
  many shows, how it went, and what the discs, rings, lines and square are.

The annotation context at the root names the classes (predator, prey, landmark,
and the cells of :mod:`igx_lite.viz.recording_layers`): hover an entity to read its
class. The arena view's bounds hold every agent of every frame.

Three timelines index the frames: ``global_step`` (the main one: episodes one
after another), ``episode`` and ``step`` (the frame within its episode; pick it
in the time panel to overlay episodes).

Rerun's 2D view draws +y downwards (rerun-io/rerun#1387), so every position in
``world/`` is stored as ``(x, -y)`` (:func:`~igx_lite.viz.recording_layers.view_xy`):
the picture has the game's +y up, as the notebooks' figures; hovering an entity
shows the stored y, the game's y negated.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from igx_lite.checkpoint import atomic_write_bytes
from igx_lite.env import CATCH_REWARD, Scene
from igx_lite.rollout import EpisodeTrace
from igx_lite.viz import palette
from igx_lite.viz.episode_layout import blueprint, view_half
from igx_lite.viz.palette import PREDATOR_COLOR_NAMES, PREDATOR_COLORS, PREY_COLORS
from igx_lite.viz.recording_checks import check_traces, episode_numbers, episode_starts, verify_recording, write_error
from igx_lite.viz.recording_layers import (CELL_CLASSES, LANDMARK, PREDATOR, PREY, GridLayer, PathLayer, SeriesLayer,
                                           TextLayer, log_layers, rgb8 as _rgb8, view_xy)

TRAIL_FRAMES = 20
"""A trail shows the agent's positions in the last this many frames of the episode."""
VIEW_CIRCLE_POINTS = 48
"""Corners of the polygon that draws an agent's view radius."""
VIEW_ALPHA = 0.35
"""Opacity of the view circle (0: invisible, 1: the agent's colour)."""
VIEW_LINE, TRAIL_LINE, ARENA_LINE = 0.004, 0.008, 0.01
"""Half-widths of the lines, in arena units."""
ARENA_HALF = 1.0
"""The arena is [-ARENA_HALF, ARENA_HALF]^2, where the prey's boundary penalty grows fast."""
LANDMARK_DRAW_ORDER, AGENT_DRAW_ORDER = 25.0, 40.0
"""Landmarks are drawn above the lines (rerun's default for lines: 20) and agents above landmarks: a predator on a
landmark stays in sight."""
Times = list[rr.TimeColumn]  # the three timelines of some frames of one episode, see episode_times

# A closed polygon of unit radius around the origin: (VIEW_CIRCLE_POINTS + 1, 2),
# the last corner repeating the first so that the outline closes exactly.
_angles = np.linspace(0.0, 2.0 * np.pi, VIEW_CIRCLE_POINTS, endpoint=False)
UNIT_CIRCLE = np.stack([np.cos(_angles), np.sin(_angles)], axis=-1)[np.r_[0:VIEW_CIRCLE_POINTS, 0]]


# ---------------------------------------------------------------------------
# The layout
# ---------------------------------------------------------------------------
def role_names(scene: Scene) -> list[str]:
    """Each agent's role, as the recordings label it: ``predator 0``..., then ``prey`` (or ``prey 0``...)."""
    return palette.role_names(scene.n_predators, scene.n_agents)


def agent_colors(scene: Scene) -> np.ndarray:
    """(n_agents, 3) floats in [0, 1]: one colour per agent (:mod:`igx_lite.viz.palette`)."""
    return palette.agent_colors(scene.n_predators, scene.n_agents)


def about_text(scene: Scene, trace: EpisodeTrace, k: int, n: int) -> str:
    """The notes beside the views while episode ``k`` (0-based) of ``n`` shows: which one it is, how it went,
    and what each drawn thing means (Markdown)."""
    P = scene.n_predators
    catches = int(round(trace.returns[0] / CATCH_REWARD))  # every predator gets CATCH_REWARD per contact
    seed = "" if trace.seed is None else f" · reset seed {trace.seed}"
    ring = ("" if scene.view_radius is None else
            f"- **Rings**: what each agent sees (radius {scene.view_radius:g}); beyond it, nothing.\n")
    colours = ", ".join(PREDATOR_COLOR_NAMES[j % len(PREDATOR_COLOR_NAMES)] for j in range(P))
    return (f"### Episode {k + 1} of {n}{seed}\n"
            f"{trace.length} steps; {catches} catch{'es' * (catches != 1)} (predators +{CATCH_REWARD:g} each, "
            f"shared); the prey's return {float(trace.returns[P:].sum()):+.1f}.\n\n"
            f"- **Discs**: predators {colours}; the prey green; grey: landmarks (obstacles).\n{ring}"
            f"- **Lines**: where each agent was in the last {TRAIL_FRAMES} frames.\n"
            f"- **Square**: the arena; outside it the prey is punished.\n"
            "- Space plays and pauses; the plots run over all the episodes.")


# ---------------------------------------------------------------------------
# Writing a file
# ---------------------------------------------------------------------------
def write_episodes(
    path: str | os.PathLike,
    scene: Scene,
    traces: Sequence[EpisodeTrace],
    *,
    global_steps: Sequence[int] | None = None,
    episodes: Sequence[int] | None = None,
    app_id: str = "igx_lite",
    recording_id: str | None = None,
    layers: Sequence[GridLayer | PathLayer | SeriesLayer | TextLayer] = (),
    default_blueprint: rrb.Blueprint | None = None,
    notes: bool = True,
) -> Path:
    """Write ``traces`` to the ``.rrd`` file ``path``, with :func:`~igx_lite.viz.episode_layout.blueprint` stored in it.

    Frame ``t`` of trace ``k`` (``t = 0..T``, frame 0 is the reset) sits at
    ``global_step = global_steps[k] + t``, ``episode = episodes[k]``, ``step = t``.
    Without ``global_steps`` the episodes follow one another: episode 0 fills
    frames ``0..T0``, episode 1 starts at ``T0 + 1``, and so on. With them,
    an episode may start on the frame where the previous one ended (a training
    loop's step counter); there the new episode's reset is what the viewer shows.
    Without ``episodes``, trace ``k`` is episode ``k``. ``layers`` are coloured
    grids drawn under the agents (e.g. curiosity maps, Go-Explore's archive) and
    paths (e.g. exploration phases), and series (e.g. training metrics).
    ``default_blueprint`` replaces :func:`~igx_lite.viz.episode_layout.blueprint` as the layout stored in the file. ``notes``: at each
    episode's first frame, the notes the layout shows beside the views (``about``, :func:`about_text`).

    The file appears under its name only once complete: it is written beside
    ``path`` under a temporary name, then renamed. Returns ``path`` as a Path.
    """
    traces = list(traces)
    check_traces(scene, traces)
    starts = episode_starts(traces, global_steps)
    episode_ids = episode_numbers(traces, episodes)

    keys = series_keys_of(traces)
    if default_blueprint is None:
        default_blueprint = blueprint(scene, keys, view_half(traces, scene.n_agents), traces)

    def log(rec: rr.RecordingStream) -> None:
        log_scene(rec, scene, keys)
        for k, (trace, start, episode) in enumerate(zip(traces, starts, episode_ids)):
            log_episode(rec, scene, trace, start, episode)
            if notes:
                text = rr.TextDocument.columns(text=[about_text(scene, trace, k, len(traces))], media_type=["text/markdown"])
                rec.send_columns("about", indexes=episode_times(start, episode, np.zeros(1, np.int64)), columns=text)
        log_layers(rec, scene, layers, _rgb8(agent_colors(scene)))

    return write_recording(path, default_blueprint, log, app_id=app_id, recording_id=recording_id)


def write_recording(path: str | os.PathLike, layout: rrb.Blueprint, log, *, app_id: str = "igx_lite",
                    recording_id: str | None = None) -> Path:
    """Write a recording to ``path``: ``layout`` stored in it, then whatever ``log(rec)`` logs to the recording
    stream ``rec`` (a stream of its own, never rerun's global one). The one way the kit writes an ``.rrd`` file
    (:func:`write_episodes`, :func:`igx_lite.viz.comparison.write_comparison`). Returns ``path`` as a Path."""
    path = Path(path)
    # rerun writes into memory, never to the disk: its file writer runs on a thread of its own that only logs a
    # failed write, and under a full disk or `ulimit -f` it could leave the flush waiting for ever. The bytes
    # then go to disk as every result of the kit does (save_recording: a clear error, the previous file kept),
    # read back before they take the file's name.
    rec = rr.RecordingStream(app_id, recording_id=recording_id)
    try:
        stream = rec.binary_stream()
        # Before logging anything, and active as well as default: in the bytes it follows the recording's own
        # header, and a viewer that has already made a layout for the recording takes a blueprint that is
        # only a default as a default for later (rerun's send_blueprint).
        rec.send_blueprint(layout, make_active=True, make_default=True)
        log(rec)
        data = stream.read(flush=True)
    except RuntimeError as err:  # rerun could not encode the recording
        raise write_error(path, err) from None
    finally:
        rec.disconnect()
    return save_recording(path, data or b"")


def save_recording(path: Path, data: bytes) -> Path:
    """Compact the recording ``data`` (:func:`compact`) and write it to ``path``: beside it under a temporary
    name, read back (:func:`~igx_lite.viz.recording_checks.verify_recording`), then renamed. Any failure is a
    :class:`~igx_lite.checkpoint.WriteError` that names the file, the previous one kept."""
    try:
        data = compact(data)
    except OSError as err:  # the compaction's scratch files: a full disk, `ulimit -f`
        raise write_error(path, err.strerror or err) from None
    except RuntimeError as err:
        raise write_error(path, err) from None
    atomic_write_bytes(path, data, check=lambda tmp: verify_recording(tmp, path))
    return path


def compact(data: bytes) -> bytes:
    """The recording ``data`` with its chunks merged by ``rerun rrd optimize`` (rerun's own tool): one chunk per
    logging call (``send_columns``) makes about a thousand small chunks in a training recording, and the viewer
    loads many small chunks slowly (the training recording drew its views in 138 s as logged, 65 s compacted, beside
    other work; the README gives today's figure)."""
    import subprocess
    import tempfile

    from igx_lite.viz.viewer import rerun_executable

    with tempfile.TemporaryDirectory(prefix="igx_rrd_") as folder:
        logged, merged = Path(folder) / "logged.rrd", Path(folder) / "merged.rrd"
        logged.write_bytes(data)
        done = subprocess.run([rerun_executable(), "rrd", "optimize", str(logged), "-o", str(merged)],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"rerun rrd optimize failed ({done.returncode}): {done.stderr.strip()[-500:]}")
        return merged.read_bytes()


def log_scene(rec: rr.RecordingStream, scene: Scene, series_keys: list[str], root: str = "") -> None:
    """Everything that never changes, logged once as static: the arena and every style.

    ``series_keys``: the reward series, ``"extrinsic"`` and the keys of the traces' extras; ``root``: a prefix
    of every entity (see :func:`log_episode`).
    """
    log_legend(rec)
    log_arena(rec, root)
    rgb = _rgb8(np.concatenate([agent_colors(scene), scene.colors[scene.n_agents :]]))  # (n_entities, 3)
    alpha = np.full((len(rgb), 1), round(255 * VIEW_ALPHA), np.uint8)
    faded = np.concatenate([rgb, alpha], axis=1)  # (n_entities, 4) RGBA
    roles = role_names(scene)
    for i, name in enumerate(scene.names):
        if i < scene.n_agents:
            entity, label, class_id = f"{root}world/agents/{name}", roles[i], PREDATOR if i < scene.n_predators else PREY
            order = AGENT_DRAW_ORDER
        else:
            entity, label, class_id = f"{root}world/landmarks/{name}", None, LANDMARK  # hover names it; labels overlap
            order = LANDMARK_DRAW_ORDER
        style = rr.Points2D.from_fields(radii=scene.radii[i], colors=rgb[i], labels=label, class_ids=class_id,
                                        show_labels=label is not None, draw_order=order)
        rec.log(entity, style, static=True)
    for i, name in enumerate(scene.names[: scene.n_agents]):
        if scene.view_radius is not None:
            ring = scene.view_radius * UNIT_CIRCLE  # around the origin; log_view_circles moves it
            ring_style = rr.LineStrips2D([ring], radii=VIEW_LINE, colors=faded[i])
            rec.log(f"{root}world/view/{name}", ring_style, static=True)
        trail_style = rr.LineStrips2D.from_fields(radii=TRAIL_LINE, colors=rgb[i])
        rec.log(f"{root}world/trails/{name}", trail_style, static=True)
        for key in series_keys:
            # Min and max of the steps a pixel holds: rerun's default, their average, drew a catch's +10 as +5.
            rec.log(f"{root}rewards/{name}/{key}", rr.SeriesLines(colors=rgb[i], names=f"{roles[i]} {key}",
                                                                  aggregation_policy="minmax"), static=True)
        rec.log(f"{root}episode/return/{name}", rr.SeriesPoints(colors=rgb[i], names=f"{roles[i]} return", markers="circle",
                                                          marker_sizes=4.0), static=True)


CLASSES = (
    (PREDATOR, "predator", PREDATOR_COLORS[0]),
    (PREY, "prey", PREY_COLORS[0]),
    (LANDMARK, "landmark", (0.25, 0.25, 0.25)),
    *CELL_CLASSES,
)
"""The annotation context's classes of the game: (class id, label, colour)."""


def log_legend(rec: rr.RecordingStream, classes=CLASSES) -> None:
    """The annotation context at the root: every entity with a class id shows its label on hover."""
    context = rr.AnnotationContext([(i, label, _rgb8(color)) for i, label, color in classes])
    rec.log("/", context, static=True)


def log_arena(rec: rr.RecordingStream, root: str = "") -> None:
    """The square the prey should stay in, as a closed outline."""
    h = ARENA_HALF
    square = [[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]]
    rec.log(f"{root}world/arena", rr.LineStrips2D([square], radii=ARENA_LINE, colors=[128, 128, 128]), static=True)


def log_episode(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, start: int, episode: int,
                root: str = "") -> None:
    """One episode, every entity at once (``send_columns``: one call per entity, not per frame), its entities
    under ``root`` (e.g. ``"maddpg/"``: ``maddpg/world/agents/...``; none by default)."""
    frames = np.arange(trace.length + 1)  # 0..T, frame 0 is the reset
    log_agents(rec, scene, trace, episode_times(start, episode, frames), root)
    log_landmarks(rec, scene, trace, episode_times(start, episode, frames[:1]), root)
    log_view_circles(rec, scene, trace, episode_times(start, episode, frames), root)
    log_trails(rec, scene, trace, episode_times(start, episode, frames), root)
    log_rewards(rec, scene, trace, episode_times(start, episode, frames[1:]), root)
    log_returns(rec, scene, trace, episode_times(start, episode, frames[-1:]), root)


def log_agents(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, times: Times, root: str = "") -> None:
    """Each agent's position at every frame (its radius and colour are static)."""
    for i, name in enumerate(scene.names[: scene.n_agents]):
        positions = view_xy(trace.positions[:, i])  # (T + 1, 2): one point per frame
        columns = rr.Points2D.columns(positions=positions)
        rec.send_columns(f"{root}world/agents/{name}", indexes=times, columns=columns)


def log_landmarks(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, times: Times, root: str = "") -> None:
    """Each landmark's position, once, at the episode's reset: landmarks never move within it."""
    for j in range(scene.n_agents, len(scene.names)):
        columns = rr.Points2D.columns(positions=view_xy(trace.positions[:1, j]))  # (1, 2)
        rec.send_columns(f"{root}world/landmarks/{scene.names[j]}", indexes=times, columns=columns)


def log_view_circles(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, times: Times, root: str = "") -> None:
    """Move each agent's view ring with it; none if the agents see everything.

    The ring itself is static, centred on the origin (:func:`log_scene`); each
    frame only translates it to the agent. One point per frame instead of a
    polygon per frame keeps files small (the polygons made 3/4 of a file).
    """
    if scene.view_radius is None:
        return
    for i, name in enumerate(scene.names[: scene.n_agents]):
        xy = view_xy(trace.positions[:, i])  # (T + 1, 2)
        xyz = np.concatenate([xy, np.zeros((len(xy), 1))], axis=1)  # transforms are 3D; z = 0
        columns = rr.Transform3D.columns(translation=xyz)
        rec.send_columns(f"{root}world/view/{name}", indexes=times, columns=columns)


def log_trails(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, times: Times, root: str = "") -> None:
    """At frame t, one strip through the agent's positions at frames max(0, t - TRAIL_FRAMES + 1)..t."""
    for i, name in enumerate(scene.names[: scene.n_agents]):
        path = view_xy(trace.positions[:, i])  # (T + 1, 2)
        strips = [path[max(0, t - TRAIL_FRAMES + 1) : t + 1] for t in range(len(path))]  # one strip per frame
        columns = rr.LineStrips2D.columns(strips=strips)
        rec.send_columns(f"{root}world/trails/{name}", indexes=times, columns=columns)


def log_rewards(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, times: Times, root: str = "") -> None:
    """Each agent's rewards at frames 1..T: ``rewards[t - 1]`` was received on the step into frame t."""
    series = {"extrinsic": trace.rewards, **trace.extras}  # each (T, n_agents)
    for i, name in enumerate(scene.names[: scene.n_agents]):
        for key, values in series.items():
            columns = rr.Scalars.columns(scalars=values[:, i])  # (T,)
            rec.send_columns(f"{root}rewards/{name}/{key}", indexes=times, columns=columns)


def log_returns(rec: rr.RecordingStream, scene: Scene, trace: EpisodeTrace, times: Times, root: str = "") -> None:
    """Each agent's episode return (sum of extrinsic rewards), at the episode's last frame."""
    for i, name in enumerate(scene.names[: scene.n_agents]):
        columns = rr.Scalars.columns(scalars=trace.returns[i : i + 1])  # (1,)
        rec.send_columns(f"{root}episode/return/{name}", indexes=times, columns=columns)


def episode_times(start: int, episode: int, steps: np.ndarray) -> Times:
    """The three timelines for the frames ``steps`` of an episode starting at ``global_step = start``."""
    return [
        rr.TimeColumn("global_step", sequence=start + steps),
        rr.TimeColumn("episode", sequence=np.full(len(steps), episode)),
        rr.TimeColumn("step", sequence=steps),
    ]


def series_keys_of(traces: list[EpisodeTrace]) -> list[str]:
    """``"extrinsic"``, then every extras key of any trace, in order of first appearance."""
    keys = {"extrinsic": None}
    for trace in traces:
        keys.update(dict.fromkeys(trace.extras))
    return list(keys)
