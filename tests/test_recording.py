"""What a recording written by igx_lite.viz.recording holds, read back from the .rrd file."""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from igx_lite.env import GameConfig, TagGame
from igx_lite.rollout import play_episode, random_policy
from igx_lite.viz import recording
from igx_lite.viz.recording import TRAIL_FRAMES, agent_colors, role_names, write_episodes
from igx_lite.viz.recording_layers import view_xy

STEPS = 10  # steps per episode: 11 frames

# rerun turns a malformed log call into a warning and drops the data; here it fails the test.
pytestmark = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")


def play(config: GameConfig, n_episodes: int, seed: int = 0):
    """``(scene, traces)``: random play, episode k reset with seed ``seed + k``."""
    game = TagGame(config)
    policy = random_policy(game.n_agents, np.random.default_rng(seed))
    return game.scene(), [play_episode(game, policy, seed + k) for k in range(n_episodes)]


def read(path) -> tuple[dict, dict]:
    """``(temporal, static)``: each maps an entity path to its columns, as Python lists.

    Temporal chunks of one entity are joined in file order (the order they were logged).
    """
    temporal, static = defaultdict(lambda: defaultdict(list)), {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        columns = {name: batch.column(name).to_pylist() for name in batch.schema.names}
        if chunk.is_static:
            static[chunk.entity_path] = columns
        else:
            for name, values in columns.items():
                temporal[chunk.entity_path][name] += values
    return temporal, static


def one_each(rows) -> np.ndarray:
    """Rows that hold one instance each (one point, one scalar) -> an array of the instances."""
    return np.array([instances[0] for instances in rows])


def rgba(rgb, alpha=255) -> int:
    """A colour as rerun stores it: 0xRRGGBBAA."""
    r, g, b = (round(255 * c) for c in rgb)
    return (r << 24) | (g << 16) | (b << 8) | alpha


@pytest.fixture(scope="module")
def episodes():
    """Three 10-step episodes; the second carries an ``intrinsic`` extra."""
    scene, traces = play(GameConfig(max_steps=STEPS), 3)
    intrinsic = np.arange(STEPS * scene.n_agents, dtype=float).reshape(STEPS, scene.n_agents)
    traces[1] = dataclasses.replace(traces[1], extras={"intrinsic": intrinsic})
    return scene, traces


@pytest.fixture(scope="module")
def recorded(episodes, tmp_path_factory):
    scene, traces = episodes
    path = write_episodes(tmp_path_factory.mktemp("rec") / "three.rrd", scene, traces)
    return path, read(path)


# ---------------------------------------------------------------------------
# The world
# ---------------------------------------------------------------------------
def test_recording_holds_every_agent_as_a_circle_per_frame_with_y_up(episodes, recorded):
    scene, traces = episodes
    _, (temporal, static) = recorded
    for i, name in enumerate(scene.names[: scene.n_agents]):
        entity = f"/world/agents/{name}"
        positions = temporal[entity]["Points2D:positions"]
        assert len(positions) == sum(t.length + 1 for t in traces)  # one row per frame
        expected = np.concatenate([t.positions[:, i] for t in traces])  # (frames, 2)
        flipped = expected * [1, -1]  # rerun draws +y down: the file holds -y
        np.testing.assert_allclose(one_each(positions), flipped, rtol=1e-6)  # float32 in the file
        assert static[entity]["Points2D:radii"] == [[pytest.approx(scene.radii[i])]]
        assert static[entity]["Points2D:colors"] == [[rgba(agent_colors(scene)[i])]]


def test_every_agent_has_its_own_colour_and_a_role_label(episodes, recorded):
    scene, _ = episodes
    _, (_, static) = recorded
    agents = scene.names[: scene.n_agents]
    colors = {static[f"/world/agents/{name}"]["Points2D:colors"][0][0] for name in agents}
    assert len(colors) == scene.n_agents
    labels = [static[f"/world/agents/{name}"]["Points2D:labels"][0][0] for name in agents]
    assert labels == ["predator 0", "predator 1", "predator 2", "prey"] == role_names(scene)
    assert static[f"/world/agents/{agents[0]}"]["Points2D:class_ids"] == [[1]]
    assert static[f"/world/agents/{agents[-1]}"]["Points2D:class_ids"] == [[2]]
    (context,) = static["/"]["AnnotationContext:context"]  # the legend of classes, at the root
    labels = {c["class_id"]: c["class_description"]["info"]["label"] for c in context[0]}
    assert {1: "predator", 2: "prey", 3: "landmark"}.items() <= labels.items()


def test_landmarks_are_circles_placed_once_per_episode_at_its_reset(episodes, recorded):
    scene, traces = episodes
    _, (temporal, static) = recorded
    for j in range(scene.n_agents, len(scene.names)):
        entity = f"/world/landmarks/{scene.names[j]}"
        assert temporal[entity]["step"] == [0, 0, 0]  # one row per episode, at its frame 0
        positions = one_each(temporal[entity]["Points2D:positions"])
        np.testing.assert_allclose(positions, [view_xy(t.positions[0, j]) for t in traces], rtol=1e-6)
        assert static[entity]["Points2D:radii"] == [[pytest.approx(scene.radii[j])]]


def test_view_ring_of_view_radius_moves_with_each_agent(episodes, recorded):
    scene, traces = episodes
    _, (temporal, static) = recorded
    for i, name in enumerate(scene.names[: scene.n_agents]):
        entity = f"/world/view/{name}"
        (ring,) = static[entity]["LineStrips2D:strips"][0]
        np.testing.assert_allclose(np.linalg.norm(ring, axis=1), scene.view_radius, rtol=1e-6)
        assert ring[0] == ring[-1]  # closed
        faded = rgba(agent_colors(scene)[i], alpha=round(255 * recording.VIEW_ALPHA))
        assert static[entity]["LineStrips2D:colors"] == [[faded]]
        translations = one_each(temporal[entity]["Transform3D:translation"])  # (frames, 3)
        expected = view_xy(np.concatenate([t.positions[:, i] for t in traces]))
        np.testing.assert_allclose(translations[:, :2], expected, rtol=1e-6)
        assert (translations[:, 2] == 0).all()


def test_no_view_rings_when_agents_see_everything(tmp_path):
    scene, traces = play(GameConfig(max_steps=3, view_radius=None), 1)
    temporal, static = read(write_episodes(tmp_path / "full.rrd", scene, traces))
    assert not [e for e in [*temporal, *static] if e.startswith("/world/view")]
    assert "/world/agents/agent_0" in temporal  # the rest is still there


def test_trail_at_each_frame_runs_through_the_last_trail_frames_positions(tmp_path):
    steps = TRAIL_FRAMES + 5  # long enough for the trail to drop its oldest points
    scene, (trace,) = play(GameConfig(max_steps=steps), 1)
    temporal, static = read(write_episodes(tmp_path / "trail.rrd", scene, [trace]))
    for i, name in enumerate(scene.names[: scene.n_agents]):
        rows = temporal[f"/world/trails/{name}"]["LineStrips2D:strips"]
        assert len(rows) == steps + 1  # one strip per frame
        for t, (strip,) in enumerate(rows):
            expected = view_xy(trace.positions[max(0, t - TRAIL_FRAMES + 1) : t + 1, i])
            np.testing.assert_allclose(strip, expected, rtol=1e-6)
        assert static[f"/world/trails/{name}"]["LineStrips2D:colors"] == [[rgba(agent_colors(scene)[i])]]


def test_arena_is_the_square_minus_one_to_one_logged_once_as_static(recorded):
    _, (temporal, static) = recorded
    assert "/world/arena" not in temporal
    (square,) = static["/world/arena"]["LineStrips2D:strips"][0]
    assert square == [[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]


# ---------------------------------------------------------------------------
# Rewards
# ---------------------------------------------------------------------------
def test_rewards_are_a_series_per_agent_at_frames_1_to_T(episodes, recorded):
    scene, traces = episodes
    _, (temporal, static) = recorded
    for i, name in enumerate(scene.names[: scene.n_agents]):
        entity = f"/rewards/{name}/extrinsic"
        rewards = one_each(temporal[entity]["Scalars:scalars"])
        np.testing.assert_allclose(rewards, np.concatenate([t.rewards[:, i] for t in traces]))
        assert temporal[entity]["step"] == list(range(1, STEPS + 1)) * 3  # rewards[t - 1] sits at frame t
        assert static[entity]["SeriesLines:names"] == [[f"{role_names(scene)[i]} extrinsic"]]
        assert static[entity]["SeriesLines:colors"] == [[rgba(agent_colors(scene)[i])]]


def test_every_extras_key_becomes_a_styled_series_per_agent(episodes, recorded):
    scene, traces = episodes
    _, (temporal, static) = recorded
    for i, name in enumerate(scene.names[: scene.n_agents]):
        entity = f"/rewards/{name}/intrinsic"
        intrinsic = one_each(temporal[entity]["Scalars:scalars"])
        np.testing.assert_allclose(intrinsic, traces[1].extras["intrinsic"][:, i])
        assert temporal[entity]["episode"] == [1] * STEPS  # only episode 1 had it
        assert static[entity]["SeriesLines:names"] == [[f"{role_names(scene)[i]} intrinsic"]]


def test_each_episode_return_is_one_point_at_its_last_frame(episodes, recorded):
    scene, traces = episodes
    _, (temporal, _) = recorded
    for i, name in enumerate(scene.names[: scene.n_agents]):
        entity = f"/episode/return/{name}"
        returns = one_each(temporal[entity]["Scalars:scalars"])
        np.testing.assert_allclose(returns, [t.returns[i] for t in traces])
        assert temporal[entity]["step"] == [STEPS] * 3


# ---------------------------------------------------------------------------
# Timelines
# ---------------------------------------------------------------------------
def test_episodes_follow_one_another_on_global_step_with_episode_and_step_beside_it(recorded):
    _, (temporal, _) = recorded
    columns = temporal["/world/agents/agent_0"]
    frames = STEPS + 1
    assert columns["global_step"] == list(range(3 * frames))
    assert columns["episode"] == [k for k in range(3) for _ in range(frames)]
    assert columns["step"] == list(range(frames)) * 3


def test_global_steps_and_episodes_place_each_episode(episodes, tmp_path):
    scene, traces = episodes
    # The second episode starts on the frame where the first ended, as a training loop counts.
    path = write_episodes(tmp_path / "placed.rrd", scene, traces[:2], global_steps=[100, 110], episodes=[7, 9])
    temporal, _ = read(path)
    columns = temporal["/world/agents/agent_0"]
    assert columns["global_step"] == list(range(100, 111)) + list(range(110, 121))
    assert columns["episode"] == [7] * 11 + [9] * 11
    rewards = temporal["/rewards/agent_0/extrinsic"]
    assert rewards["global_step"] == list(range(101, 111)) + list(range(111, 121))  # frames 1..T


def test_the_file_stores_the_default_blueprint_and_the_given_ids(episodes, tmp_path):
    scene, traces = episodes
    path = write_episodes(tmp_path / "ids.rrd", scene, traces[:1], app_id="tag_test", recording_id="run_42")
    reader = RrdReader(path)
    (rec,) = reader.recordings()
    assert (rec.application_id, rec.recording_id) == ("tag_test", "run_42")
    (stored,) = reader.blueprints()
    parts = {chunk.entity_path for chunk in reader.stream(store=stored)}
    assert "/time_panel" in parts
    assert any(p.endswith("/VisualBounds2D") for p in parts)  # the arena view's bounds


def blueprint_views(path) -> dict:
    """The stored blueprint's views: entity path of each view -> its columns (name, origin, ...)."""
    reader = RrdReader(path)
    (stored,) = reader.blueprints()
    views = defaultdict(dict)
    for chunk in reader.stream(store=stored):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            views[chunk.entity_path][name] = batch.column(name).to_pylist()
    return views


def view_bounds(views: dict) -> dict:
    """Each spatial view's name -> its visual bounds (x_range, y_range)."""
    names = {p: v["ViewBlueprint:display_name"][0][0] for p, v in views.items() if "ViewBlueprint:display_name" in v}
    return {names[p.rsplit("/", 1)[0]]: v["VisualBounds2D:range"][0][0] for p, v in views.items()
            if p.endswith("/VisualBounds2D")}


def test_the_arena_fills_its_view_and_a_zoomed_out_view_holds_every_agent_of_every_frame(episodes, tmp_path):
    from igx_lite.viz.episode_layout import VIEW_BOUNDS_HALF

    scene, traces = episodes
    far = dataclasses.replace(traces[0], positions=traces[0].positions.copy())
    far.positions[3, 1] = [-7.5, 2.0]  # a predator far off the arena
    bounds = view_bounds(blueprint_views(write_episodes(tmp_path / "far.rrd", scene, [far])))
    arena = next(b for name, b in bounds.items() if name.startswith("arena"))
    assert arena["x_range"] == [-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF] == arena["y_range"]  # the arena, plus a margin
    every = next(b for name, b in bounds.items() if name.startswith("zoomed out"))
    assert every["x_range"][0] <= -7.5 and every["x_range"][1] >= 7.5 and every["y_range"][0] <= -7.5


def test_the_layout_opens_for_a_first_look(recorded):
    """Side panels collapsed, the timeline paused, titles that begin with what distinguishes them."""
    path, _ = recorded
    views = blueprint_views(path)
    parts = set(views)
    assert {"/blueprint_panel", "/selection_panel", "/time_panel"} <= parts, sorted(parts)
    collapsed, paused = rrb.components.PanelState.Collapsed.value, rrb.components.PlayState.Paused.value
    assert views["/blueprint_panel"]["PanelBlueprint:state"] == [[collapsed]]
    assert views["/selection_panel"]["PanelBlueprint:state"] == [[collapsed]]
    assert views["/time_panel"]["TimePanelBlueprint:play_state"] == [[paused]]
    names = [v["ViewBlueprint:display_name"][0][0] for v in views.values() if "ViewBlueprint:display_name" in v]
    assert all(not name.startswith(("predator", "Predator")) for name in names) and len(set(names)) == len(names)


def test_intrinsic_rewards_have_their_own_plot_apart_from_extrinsic(episodes, recorded):
    path, _ = recorded
    names = [v["ViewBlueprint:display_name"][0][0] for v in blueprint_views(path).values() if "ViewBlueprint:display_name" in v]
    assert "intrinsic rewards · every agent (arena colours)" in names
    assert "rewards · predators (shared, 3 alike: one line)" in names and "rewards · prey (green)" in names


def test_writing_leaves_the_global_recording_alone(episodes, tmp_path):
    scene, traces = episodes
    before = rr.get_global_data_recording()
    write_episodes(tmp_path / "g.rrd", scene, traces[:1])
    assert rr.get_global_data_recording() is before


# ---------------------------------------------------------------------------
# Files and errors
# ---------------------------------------------------------------------------
def test_writing_creates_parent_folders_and_leaves_only_the_result(episodes, tmp_path):
    scene, traces = episodes
    path = write_episodes(str(tmp_path / "a" / "b" / "out.rrd"), scene, traces)
    assert path == tmp_path / "a" / "b" / "out.rrd"
    assert [p.name for p in path.parent.iterdir()] == ["out.rrd"]  # no temporary file beside it


def test_a_crash_while_writing_keeps_the_old_file_and_leaves_no_temporary_file(episodes, tmp_path, monkeypatch):
    scene, traces = episodes
    path = write_episodes(tmp_path / "out.rrd", scene, traces[:1])
    old = path.read_bytes()

    def crash(*args, **kwargs):
        raise RuntimeError("crash in the middle of writing")

    monkeypatch.setattr(recording, "log_trails", crash)
    with pytest.raises(RuntimeError, match="crash in the middle"):
        write_episodes(path, scene, traces)
    assert path.read_bytes() == old
    assert [p.name for p in tmp_path.iterdir()] == ["out.rrd"]


def _bad_inputs():
    """``(description, arguments, keyword arguments, message)``: each one thing wrong."""
    scene, traces = play(GameConfig(max_steps=3), 2)
    _, other = play(GameConfig(max_steps=3, n_landmarks=3), 1)  # one entity more than the scene
    misshapen = dataclasses.replace(traces[0], extras={"intrinsic": np.zeros((3, 2))})
    clashing = dataclasses.replace(traces[0], extras={"extrinsic": traces[0].rewards})
    good = (scene, traces)
    return [
        ("positions of another game", (scene, other), {}, r"traces\[0\]\.positions has shape \(4, 7, 2\)"),
        ("global_steps too short", good, {"global_steps": [0]}, "global_steps has 1 entries; expected one per trace"),
        ("global_steps overlapping", good, {"global_steps": [0, 2]}, r"global_steps\[1\] = 2 overlaps episode 0"),
        ("global_steps not integers", good, {"global_steps": [0.0, 5.0]}, "expected integers"),
        ("episodes too long", good, {"episodes": [0, 1, 2]}, "episodes has 3 entries"),
        ("extras of the wrong shape", (scene, [misshapen]), {}, r"extras\['intrinsic'\] has shape \(3, 2\)"),
        ("an extras key named extrinsic", (scene, [clashing]), {}, "other than 'extrinsic'"),
        ("no traces", (scene, []), {}, "traces is empty"),
    ]


BAD_INPUTS = _bad_inputs()


@pytest.mark.parametrize(("what", "args", "kwargs", "message"), BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_raises_one_clear_error_and_writes_nothing(what, args, kwargs, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        write_episodes(tmp_path / "out" / "bad.rrd", *args, **kwargs)
    assert not (tmp_path / "out").exists()


def test_episode_recordings_open_paused_on_the_global_step_timeline(episodes, tmp_path):
    """Not playing away from the reader: the time panel opens paused, on the global step (Space plays it, as the
    notes say)."""
    from rerun.blueprint.components import PlayState

    scene, traces = episodes
    path = write_episodes(tmp_path / "play.rrd", scene, traces)
    reader = RrdReader(path)
    (stored,) = reader.blueprints()
    panel = {}
    for chunk in reader.stream(store=stored):
        if chunk.entity_path == "/time_panel":
            batch = chunk.to_record_batch()
            panel.update({name: batch.column(name).to_pylist() for name in batch.schema.names})
    assert panel["TimePanelBlueprint:timeline"] == [["global_step"]]
    assert panel["TimePanelBlueprint:play_state"] == [[PlayState.Paused.value]]
    notes = read(path)[0]["/about"]["TextDocument:text"]
    assert all("Space plays and pauses" in t[0] for t in notes)


# ---------------------------------------------------------------------------
# Read at a glance, at 1500 x 900 (issue 37): the stored layout and styles
# ---------------------------------------------------------------------------
SCREEN = (1500, 830)
"""The viewer's room for views at 1500 x 900 in a browser, side panels and time panel collapsed (measured in
headless Chromium: a 36 px top bar and a 34 px play bar)."""
PLOT_HEIGHT = 200
"""Every plot pane is at least this tall at :data:`SCREEN` (the layout before this gave five plots about 70 px)."""


def pane_sizes(views: dict, screen=SCREEN) -> dict:
    """Each view's name -> its pane's (width, height) in pixels on ``screen``, as the stored blueprint's containers
    share it out (Horizontal and Vertical by their shares, Grid by its columns, Tabs each child the whole)."""
    import uuid

    def key(entity):
        return entity.rsplit("/", 1)[-1]

    parts = {f"{kind}/{key(e)}": v for e, v in views.items() for kind in ("view", "container")
             if e.startswith(f"/{kind}/") and e.count("/") == 2}
    root = "container/" + str(uuid.UUID(bytes=bytes(views["/viewport"]["ViewportBlueprint:root_container"][0][0])))
    sizes = {}

    def share(n, shares):
        shares = shares or [1.0] * n
        return [s / sum(shares) for s in shares]

    def place(part, w, h):
        v = parts[part]
        if part.startswith("view/"):
            sizes[v["ViewBlueprint:display_name"][0][0]] = (w, h)
            return
        kind, children = v["ContainerBlueprint:container_kind"][0][0], v["ContainerBlueprint:contents"][0]
        if kind == 1:  # tabs
            for c in children:
                place(c, w, h)
        elif kind == 2:  # horizontal
            for c, s in zip(children, share(len(children), (v.get("ContainerBlueprint:col_shares") or [None])[0])):
                place(c, w * s, h)
        elif kind == 3:  # vertical
            for c, s in zip(children, share(len(children), (v.get("ContainerBlueprint:row_shares") or [None])[0])):
                place(c, w, h * s)
        else:  # grid
            cols = (v.get("ContainerBlueprint:grid_columns") or [[None]])[0][0] or 1
            rows = -(-len(children) // cols)
            for c in children:
                place(c, w / cols, h / rows)

    place(root, *screen)
    return sizes


def unlabelled_agents(views: dict, scene, root: str = "") -> dict:
    """Each spatial view's name -> the agents whose name labels it hides (an override ``show_labels=False``)."""
    names = {e.rsplit("/", 1)[-1]: v["ViewBlueprint:display_name"][0][0] for e, v in views.items()
             if e.startswith("/view/") and "ViewBlueprint:display_name" in v}
    hidden = defaultdict(set)
    for entity, v in views.items():
        if "/overrides/" in entity and v.get("Points2D:show_labels") == [[False]]:
            view = entity.split("/")[2]
            hidden[names[view]].add(entity.split("/overrides/")[1].split("/visualizers/")[0])
    return hidden


def test_zoomed_out_views_draw_no_name_labels_where_agents_overlap(episodes, recorded):
    """Zoomed out, the agents are a few pixels apart: their labels were a smudge, so that view hides them all."""
    scene, _ = episodes
    path, _ = recorded
    hidden = unlabelled_agents(blueprint_views(path), scene)
    assert hidden["zoomed out · every frame"] == {f"world/agents/{n}" for n in scene.names[: scene.n_agents]}
    assert not any(name.startswith("arena") for name in hidden)  # the arena keeps its labels


def test_agents_are_drawn_above_landmarks_and_landmarks_above_lines(episodes, recorded):
    scene, _ = episodes
    _, (_, static) = recorded
    agents = {static[f"/world/agents/{n}"]["Points2D:draw_order"][0][0] for n in scene.names[: scene.n_agents]}
    landmarks = {static[f"/world/landmarks/{n}"]["Points2D:draw_order"][0][0] for n in scene.names[scene.n_agents :]}
    assert min(agents) > max(landmarks) > 20.0  # rerun draws lines (rings, trails, the arena) at 20 by default


def test_every_plot_pane_is_tall_enough_to_read_at_1500_by_900(episodes, recorded):
    path, _ = recorded
    views = blueprint_views(path)
    sizes = pane_sizes(views)
    plots = {n: s for n, s in sizes.items() if n.startswith(("rewards", "intrinsic", "returns"))}
    assert len(plots) == 4 and all(h >= PLOT_HEIGHT for _, h in plots.values()), plots
    arena = next(s for n, s in sizes.items() if n.startswith("arena"))
    assert min(arena) >= 550, arena  # the arena stays the largest view
    collapsed = rrb.components.PanelState.Collapsed.value
    assert views["/time_panel"]["TimePanelBlueprint:state"] == [[collapsed]]  # its play bar only, no entity tree


def test_plots_have_no_legend_box_one_line_for_shared_rewards_and_room_around_their_values(episodes, recorded):
    """A legend box covered the first episode: the titles name the lines instead. The predators share their
    rewards, so one line stands for them; each y range holds its values with a margin (a +10 is not cut)."""
    scene, traces = episodes
    path, _ = recorded
    views = blueprint_views(path)
    names = {e.rsplit("/", 1)[-1]: v["ViewBlueprint:display_name"][0][0] for e, v in views.items()
             if e.startswith("/view/") and "ViewBlueprint:display_name" in v}
    legends = {names[e.split("/")[2]]: v["PlotLegend:visible"] for e, v in views.items() if "PlotLegend:visible" in v}
    assert len(legends) == 4 and all(v == [[False]] for v in legends.values()), legends
    queries = {names[e.split("/")[2]]: v["ViewContents:query"][0] for e, v in views.items() if "ViewContents:query" in v}
    predators = next(q for n, q in queries.items() if n.startswith("rewards · predators"))
    assert predators == [f"+ /rewards/{scene.names[0]}/extrinsic"]
    ranges = {names[e.split("/")[2]]: v["ScalarAxis:range"][0][0] for e, v in views.items() if "ScalarAxis:range" in v}
    top = max(float(t.rewards[:, 0].max()) for t in traces)
    prey = min(float(t.rewards[:, 3].min()) for t in traces)
    assert next(r for n, r in ranges.items() if n.startswith("rewards · predators"))[1] > top
    assert next(r for n, r in ranges.items() if n.startswith("rewards · prey"))[0] < prey


def test_the_notes_say_which_episode_shows_and_what_the_rings_are(episodes, recorded):
    _, traces = episodes
    _, (temporal, _) = recorded
    notes = temporal["/about"]
    texts = [t[0] for t in notes["TextDocument:text"]]
    assert notes["step"] == [0] * len(traces) and notes["episode"] == list(range(len(traces)))
    assert [t.splitlines()[0] for t in texts] == [f"### Episode {k + 1} of {len(traces)} · reset seed {t.seed}"
                                                  for k, t in enumerate(traces)]
    assert all("**Rings**" in t and "radius 0.5" in t for t in texts)


def test_every_committed_episode_recording_holds_the_same_ten_test_episodes():
    """Every episode recording under data/ (each regime's, its full-view twin, experiment 4's) shows
    RECORDED_EPISODES test episodes; the per-step regime's held 2 and every full-view recording 1."""
    from igx_lite.experiments.sweeps import RECORDED_EPISODES
    from igx_lite.lab.files import repository_root

    counts = {}
    for path in sorted((repository_root() / "data").glob("*/recordings/*.rrd")):
        if path.name.startswith("training_"):
            continue  # a training run's pictures, not test episodes
        episodes = set()
        for chunk in RrdReader(path).stream():
            if not chunk.is_static and chunk.entity_path.endswith("/world/agents/adversary_0"):
                episodes |= set(chunk.to_record_batch().column("episode").to_pylist())
        counts[str(path.relative_to(repository_root()))] = len(episodes)
    assert len(counts) == 29 and set(counts.values()) == {RECORDED_EPISODES}, counts
