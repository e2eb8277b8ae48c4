"""Recording a training run: episodes, exploration segments, archive, frontier, the policy's cells and detachment."""

import dataclasses
from collections import defaultdict

import numpy as np
import pytest
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from igx_lite.detachment import Coverage
from igx_lite.env import GameConfig
from igx_lite.goexplore import ARENA, GoExploreConfig, cells_of
from igx_lite.maddpg import MADDPGConfig
from igx_lite.train import Trainer
from igx_lite.train_config import TrainConfig
from igx_lite.viz.training_recording import TrainingRecorder

TINY = TrainConfig(method="igx", episodes=6, seed=0, game=GameConfig(max_steps=12), eval_every=2, eval_episodes=1,
                   test_episodes=1, checkpoint_every=2, goexplore=GoExploreConfig(explore_steps=7),
                   maddpg=MADDPGConfig(hidden=8, batch_size=16, warmup=16, update_every=4))
# rerun turns a malformed log call into a warning and drops the data; here it fails the test.
pytestmark = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")
WINDOW = 1  # evaluation intervals that count as recent in the runs below: short, so that some cells are detached


def rows_by_entity(path):
    """Entity path -> its temporal rows (static styles left out)."""
    rows = defaultdict(int)
    for chunk in RrdReader(path).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    return rows


def temporal_columns(path, entity):
    """The columns of ``entity``'s temporal chunks, joined in file order."""
    columns = defaultdict(list)
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                columns[name] += batch.column(name).to_pylist()
    return columns


def blueprint_views(path):
    """The stored blueprint: entity path -> its columns."""
    reader = RrdReader(path)
    (stored,) = reader.blueprints()
    parts = defaultdict(dict)
    for chunk in reader.stream(store=stored):
        batch = chunk.to_record_batch()
        parts[chunk.entity_path].update({name: batch.column(name).to_pylist() for name in batch.schema.names})
    return parts


def train_and_record(config, every, tmp_path):
    """``(trainer, recorder, path, positions)``: a run recorded with a short recent window, and the
    positions (T + 1, E, 2) of every training episode, kept beside the recorder."""
    trainer, recorder, positions = Trainer(config), TrainingRecorder(every=every), []
    trainer.coverage = Coverage(trainer.game.n_agents, config.goexplore.cell_size, window=WINDOW)

    def on_episode(t):
        positions.append(t.last_episode["positions"])
        recorder(t)

    trainer.train(progress=False, on_episode=on_episode)
    return trainer, recorder, recorder.write(tmp_path / "train.rrd", trainer), positions


@pytest.fixture(scope="module")
def igx_run(tmp_path_factory):
    return train_and_record(TINY, 2, tmp_path_factory.mktemp("igx"))


def test_an_igx_training_recording_shows_episodes_exploration_archive_frontier_and_policy_cells(igx_run):
    trainer, recorder, path, _ = igx_run
    assert recorder.episodes == [2, 4, 6], "the episode that ends each picture's stretch, counted from 1"
    assert recorder.starts == [1 * (12 + 7), 3 * (12 + 7), 5 * (12 + 7)], "episodes sit at their global step, exploration included"
    rows = rows_by_entity(path)
    for name in trainer.game.agent_names:
        assert rows[f"/world/agents/{name}"] >= 3 * 13
        assert rows[f"/world/exploration/{name}"] == 3
        assert rows[f"/world/archive/{name}"] == 3 and rows[f"/world/policy_cells/{name}"] == 3
        assert rows[f"/world/frontier/{name}"] == 3  # an empty picture clears the previous frontier
        assert rows[f"/world/policy_cells/{name}/detached"] == 3  # one per picture, as the archive and policy cells


def test_the_detachment_layer_holds_exactly_the_cells_the_detachment_measure_counts(igx_run):
    trainer, recorder, path, positions = igx_run
    size, evaluations = TINY.goexplore.cell_size, [row["episode"] for row in trainer.metrics]
    assert evaluations == [2, 4, 6]
    names = trainer.game.agent_names
    for i, name in enumerate(names):
        columns = temporal_columns(path, f"/world/policy_cells/{name}/detached")
        assert columns["episode"] == evaluations
        ever, counted = set(), 0
        for k, (evaluation, row) in enumerate(zip(evaluations, trainer.metrics)):
            # The measure, recomputed from the episodes: arena cells of the interval, of all intervals so far.
            intervals = [positions[e][:, i] for e in range(evaluation - TINY.eval_every, evaluation)]
            cells = set()
            for xy in intervals:
                inside = np.all(np.abs(xy) < ARENA, axis=1)
                cells |= set(map(tuple, cells_of(xy[inside], size).tolist()))
            ever |= cells
            detached = ever - cells  # WINDOW = 1: only this interval is recent
            counted += len(detached)
            stored = np.array(columns["Points2D:positions"][k]).reshape(-1, 2) * [1, -1]  # back to the game's y
            stored_cells = set(map(tuple, np.floor(stored / size + 1e-6).astype(int).tolist()))
            assert stored_cells == detached, (name, evaluation)
            assert row[f"detachment_{name}"] == pytest.approx(len(detached) / len(ever))
        assert recorder.detached[evaluations[-1]][i] == trainer.coverage.detached_cells(i)
    assert counted > 0, "the run should detach from some cells, or this test checks nothing"


def test_metrics_are_series_per_agent_at_every_evaluation(igx_run):
    trainer, _, path, _ = igx_run
    for name in trainer.game.agent_names:
        for key in ("detachment", "cells_ever", "cells_recent", "archive_size"):
            columns = temporal_columns(path, f"/metrics/{name}/{key}")
            assert columns["episode"] == [row["episode"] for row in trainer.metrics]
            values = [scalars[0] for scalars in columns["Scalars:scalars"]]
            assert values == pytest.approx([row[f"{key}_{name}"] for row in trainer.metrics])


def test_every_layer_sits_on_the_episode_and_global_step_timelines_and_none_on_log_time(igx_run):
    _, _, path, _ = igx_run
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            continue
        timelines = set(chunk.to_record_batch().schema.names)
        assert {"episode", "global_step"} <= timelines, chunk.entity_path
        assert "log_time" not in timelines and "log_tick" not in timelines, chunk.entity_path


def test_layers_keep_one_colour_scale_over_the_whole_run(igx_run):
    _, recorder, _, _ = igx_run
    scales = {(layer.path.split("/")[0], layer.colormap, layer.vmin, layer.vmax, layer.color) for layer in recorder.layers}
    assert {s for s in scales if s[0] in ("archive", "policy_cells") and s[4] is None} == {
        ("archive", "viridis", 0.0, 6.0, None), ("policy_cells", "magma_r", 0.0, 6.0, None)}
    detached = {layer.color for layer in recorder.layers if layer.path.endswith("/detached")}
    assert len(detached) == 1  # one warning colour


def test_the_default_blueprint_shows_each_agents_archive_policy_cells_and_detached_cells_apart(igx_run):
    trainer, _, path, _ = igx_run
    parts = blueprint_views(path)
    names = [p["ViewBlueprint:display_name"][0][0] for p in parts.values() if "ViewBlueprint:display_name" in p]
    for role in ("predator 0", "predator 1", "predator 2", "prey"):
        for view in ("archive", "policy cells", "detached", "whole archive"):
            assert names.count(f"{view} · {role}") == 1, (role, view)  # what the view shows first, then whose
        for view in ("detachment · {} · share", "cells · {} · cells", "archive size · {} · cells"):
            assert names.count(view.format(role) + " by episode") == 1, (role, view)  # then its axes, in words
    assert "Legend" in names
    assert parts["/time_panel"]["TimePanelBlueprint:timeline"] == [["episode"]]
    collapsed, following = rrb.components.PanelState.Collapsed.value, rrb.components.PlayState.Following.value
    assert parts["/blueprint_panel"]["PanelBlueprint:state"] == [[collapsed]]
    assert parts["/selection_panel"]["PanelBlueprint:state"] == [[collapsed]]
    assert parts["/time_panel"]["TimePanelBlueprint:play_state"] == [[following]]  # opens on the last picture
    queries = [q for p in parts.values() for q in p.get("ViewContents:query", [[]])[0]]
    assert "+ /world/policy_cells/agent_0/detached" in queries and "+ /world/policy_cells/agent_0" in queries
    # The maps (3 per agent, and its whole archive: 16 views) draw no agent's name label over their cells: an
    # override for each of the 4 agents in each view (a view default would lose to the agent's own label).
    unlabelled = [entity for entity, p in parts.items() if "/overrides/world/agents/" in entity
                  and p.get("Points2D:show_labels") == [[False]]]
    assert len(unlabelled) == 16 * 4, len(unlabelled)
    # and draw the arena's border wider, over the cells
    from igx_lite.viz.training_recording import MAP_ARENA_LINE

    borders = [p for entity, p in parts.items() if "/overrides/world/arena" in entity and "LineStrips2D:radii" in p]
    assert len(borders) == 16 and all(p["LineStrips2D:radii"] == [[pytest.approx(MAP_ARENA_LINE)]] for p in borders), borders[:1]


def test_the_curves_plot_detachment_its_two_counts_and_the_archive_size_apart_named_in_words(igx_run):
    """The archive grows to thousands of cells: on the axis of cells_ever and cells_recent, the two numbers
    detachment is made of, it flattened them. Each line is named in words, and each title names its axes."""
    trainer, _, path, _ = igx_run
    parts = blueprint_views(path)
    views = {e.rsplit("/", 1)[-1]: p["ViewBlueprint:display_name"][0][0] for e, p in parts.items()
             if e.startswith("/view/") and "ViewBlueprint:display_name" in p}
    queries = {views[e.split("/")[2]]: p["ViewContents:query"][0] for e, p in parts.items() if "ViewContents:query" in p}
    name = trainer.game.agent_names[0]
    assert queries["cells · predator 0 · cells by episode"] == [f"+ /metrics/{name}/cells_ever",
                                                                f"+ /metrics/{name}/cells_recent"]
    assert queries["archive size · predator 0 · cells by episode"] == [f"+ /metrics/{name}/archive_size"]
    assert queries["detachment · predator 0 · share by episode"] == [f"+ /metrics/{name}/detachment"]
    # The counts' axis reaches beyond the arena's cells, so that cells_ever, which can reach them all, is not drawn
    # on the plot's edge; a plot of one line has no legend box (its title names it), the counts' sits below them.
    from igx_lite.viz.training_recording import arena_cells

    ranges = {views[e.split("/")[2]]: p["ScalarAxis:range"][0][0] for e, p in parts.items() if "ScalarAxis:range" in p}
    assert ranges["cells · predator 0 · cells by episode"][1] > arena_cells(trainer.config.goexplore.cell_size) == 100
    legends = {views[e.split("/")[2]]: p for e, p in parts.items() if e.endswith("/PlotLegend")}
    assert legends["detachment · prey · share by episode"]["PlotLegend:visible"] == [[False]]
    assert legends["cells · prey · cells by episode"].get("PlotLegend:visible") in (None, [[True]])
    _, static = read_static(path)
    legends = {e: p["SeriesLines:names"][0][0] for e, p in static.items() if e.startswith("/metrics/")}
    assert legends[f"/metrics/{name}/cells_recent"] == "predator 0: cells visited lately"
    assert all("_" not in words for words in legends.values()), legends


def read_static(path):
    static = {}
    for chunk in RrdReader(path).stream():
        if chunk.is_static:
            batch = chunk.to_record_batch()
            static[chunk.entity_path] = {n: batch.column(n).to_pylist() for n in batch.schema.names}
    return None, static


def test_the_legend_says_what_the_space_key_does_in_the_state_the_viewer_opens_in(igx_run):
    """Space toggles play and pause. The recording opens following (playing, on the last picture), so the legend
    must say that Space pauses it; it said "click the time bar ... then Space plays"."""
    from igx_lite.viz.training_recording import SPACE_DOES

    _, _, path, _ = igx_run
    parts = blueprint_views(path)
    states = {v.value: k.lower() for k, v in rrb.components.PlayState.__members__.items()}
    opens = states[parts["/time_panel"]["TimePanelBlueprint:play_state"][0][0]]
    legend = read_static(path)[1]["/legend"]["TextDocument:text"][0][0]
    assert opens == "following" and SPACE_DOES[opens] == "pauses"
    assert "Space pauses it" in legend and "then Space plays" not in legend


def test_archive_cells_are_discs_with_gaps_on_a_log_scale_under_the_arenas_border(igx_run):
    """At the last picture the archive was a wall of touching dark discs, the arena's border under it: the discs
    now leave gaps, the border is drawn above them, and the colours spread on a log scale of the episode found."""
    from igx_lite.viz.recording_layers import LAYER_DRAW_ORDER, layer_colors

    trainer, recorder, path, _ = igx_run
    _, static = read_static(path)
    name = trainer.game.agent_names[0]
    cell = trainer.config.goexplore.cell_size
    assert static[f"/world/archive/{name}"]["Points2D:radii"][0][0] < 0.45 * cell
    assert static[f"/world/archive/{name}"]["Points2D:draw_order"][0][0] == LAYER_DRAW_ORDER < 20.0  # lines: 20
    last = [layer for layer in recorder.layers if layer.path == f"archive/{name}"][-1]
    assert last.scale == "log"
    # In a run of 500 episodes, a cell found in episode 10 is far from one found in episode 0 (linear: 2% of the map).
    early = dataclasses.replace(last, values=np.array([0.0, 10.0]), vmax=500.0)
    shades = layer_colors(early).astype(float)  # (2, 3) in 0..255
    assert np.abs(shades[1] - shades[0]).sum() > 150
    assert np.abs(layer_colors(dataclasses.replace(early, scale="linear")).astype(float)[1] - shades[0]).sum() < 30


def test_an_icm_training_recording_has_no_archive_but_the_policy_cells_and_detachment(tmp_path):
    trainer, _, path, _ = train_and_record(TINY.with_(method="icm"), 3, tmp_path)
    rows = rows_by_entity(path)
    assert not any("archive" in e or "exploration" in e for e in rows)
    assert rows["/world/policy_cells/agent_0"] == rows["/world/policy_cells/agent_0/detached"] == 2  # pictures after 3, 6
    names = [p["ViewBlueprint:display_name"][0][0] for p in blueprint_views(path).values()
             if "ViewBlueprint:display_name" in p]
    assert not any("archive" in n for n in names) and "detached · prey" in names


def test_a_curious_runs_recording_carries_its_curiosity_per_step_and_per_episode(tmp_path):
    """Each recorded episode's intrinsic rewards, from the module as it stood at the episode's end, and a
    series of their means; the last one recomputed here from the module that trained."""
    trainer, recorder, path, _ = train_and_record(TINY.with_(method="icm"), 1, tmp_path)
    assert len(recorder.curiosity) == len(recorder.traces) == trainer.config.episodes
    last = recorder.traces[-1]
    assert last.extras["intrinsic"].shape == last.rewards.shape
    # The final recorded episode's intrinsic rewards are the module's at the end of training.
    import torch
    from igx_lite.env import TagGame

    game = TagGame(trainer.config.game)
    observations = [game.reset(seed=last.seed)] + [game.step(a)[0] for a in last.actions]
    obs = torch.from_numpy(np.array(observations))
    expected = trainer.curiosity.intrinsic_reward(obs[:-1], torch.from_numpy(last.actions), obs[1:]).numpy()
    assert recorder.episodes[-1] == trainer.episode  # recorded after the last episode: nothing learnt since
    assert np.allclose(last.extras["intrinsic"], expected) and expected.max() > 0
    for i, name in enumerate(trainer.game.agent_names):
        steps = temporal_columns(path, f"/rewards/{name}/intrinsic")
        assert len(steps["Scalars:scalars"]) == sum(t.length for t in recorder.traces)
        series = temporal_columns(path, f"/metrics/{name}/curiosity")
        assert series["episode"] == recorder.episodes
        assert [v[0] for v in series["Scalars:scalars"]] == pytest.approx([m[i] for m in recorder.curiosity])
    names = [p["ViewBlueprint:display_name"][0][0] for p in blueprint_views(path).values()
             if "ViewBlueprint:display_name" in p]
    assert names.count("curiosity · prey · reward by episode") == 1


def test_every_column_of_a_picture_is_drawn_at_the_same_episodes_the_last_included(igx_run):
    """The archive, the policy's cells and the detached cells agree in time: the same episodes (the number of
    episodes played), ending with the run's last, and the same global step, after the phase that followed."""
    trainer, _, path, _ = igx_run
    for name in trainer.game.agent_names:
        seen = {layer: temporal_columns(path, f"/world/{layer}") for layer in
                (f"archive/{name}", f"policy_cells/{name}", f"policy_cells/{name}/detached")}
        episodes = {layer: columns["episode"] for layer, columns in seen.items()}
        steps = {layer: columns["global_step"] for layer, columns in seen.items()}
        assert all(e == [2, 4, TINY.episodes] for e in episodes.values()), episodes
        assert all(s == [k * (12 + 7) for k in (2, 4, 6)] for s in steps.values()), steps
