"""What a side-by-side recording written by igx_lite.viz.comparison holds, read back from the .rrd file."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import rerun.blueprint as rrb

from igx_lite.env import CATCH_REWARD, GameConfig, TagGame
from igx_lite.rollout import play_episode, random_policy
from igx_lite.viz.comparison import arm_root, write_comparison
from igx_lite.viz.palette import FALLBACK_COLORS, label_colors, method_color
from igx_lite.viz.episode_layout import VIEW_BOUNDS_HALF, view_half
from test_recording import blueprint_views, one_each, read, rgba, unlabelled_agents, view_bounds

STEPS = 10
pytestmark = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")


def arm(seed: int, n: int = 3, steps: int = STEPS):
    """Random play from the resets 0..n-1, with actions drawn from ``seed``: one arm's episodes."""
    game = TagGame(GameConfig(max_steps=steps))
    policy = random_policy(game.n_agents, np.random.default_rng(seed))
    return game.scene(), [play_episode(game, policy, k) for k in range(n)]


def with_catches(trace, steps):
    """``trace`` with a catch (CATCH_REWARD to every predator) on each of ``steps``."""
    rewards = trace.rewards.copy()
    rewards[steps, :3] += CATCH_REWARD
    return dataclasses.replace(trace, rewards=rewards)


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    scene, a = arm(1)
    _, b = arm(2)
    a[1] = with_catches(a[1], [2, 5])
    b[1] = with_catches(b[1], [7])
    path = write_comparison(tmp_path_factory.mktemp("cmp") / "cmp.rrd", scene, {"MADDPG": a, "Go-Explore (live)": b})
    return scene, a, b, path, read(path)


def test_each_arm_plays_in_its_own_arena_from_the_same_frames(compared):
    scene, a, b, _, (temporal, static) = compared
    for label, traces in (("MADDPG", a), ("Go-Explore (live)", b)):
        root = arm_root(label)
        assert f"/{root}world/arena" in static
        for i, name in enumerate(scene.names[: scene.n_agents]):
            rows = temporal[f"/{root}world/agents/{name}"]
            got = one_each(rows["Points2D:positions"])
            want = np.concatenate([t.positions[:, i] * [1.0, -1.0] for t in traces])
            np.testing.assert_allclose(got, want, rtol=1e-6)
    # Episode k of both arms on the same global steps: 11 frames each, one after another.
    steps = {label: temporal[f"/{arm_root(label)}world/agents/{scene.names[0]}"]["global_step"]
             for label in ("MADDPG", "Go-Explore (live)")}
    assert steps["MADDPG"] == steps["Go-Explore (live)"] == list(range(3 * (STEPS + 1)))


def test_catches_so_far_and_per_episode_count_every_contact_in_the_arms_colour(compared):
    _, a, b, _, (temporal, static) = compared
    so_far = one_each(temporal["/catches/so_far/maddpg"]["Scalars:scalars"])
    assert so_far.shape == (3 * (STEPS + 1),)
    episode_1 = so_far[STEPS + 1 : 2 * (STEPS + 1)]  # frames 0..T of the second episode
    base = np.concatenate([[0.0], np.cumsum(arm(1)[1][1].rewards[:, 0] / CATCH_REWARD)])
    np.testing.assert_allclose(episode_1 - base, [0, 0, 0, 1, 1, 1, 2, 2, 2, 2, 2])  # catches on steps 2 and 5
    per_episode = one_each(temporal["/catches/per_episode/go_explore_live"]["Scalars:scalars"])
    np.testing.assert_allclose(per_episode, [t.rewards[:, 0].sum() / CATCH_REWARD for t in b])
    assert static["/catches/so_far/maddpg"]["SeriesLines:colors"] == [[rgba(method_color("MADDPG"))]]
    assert static["/catches/per_episode/go_explore_live"]["SeriesPoints:names"] == [["Go-Explore (live)"]]


def test_the_layout_puts_the_arenas_side_by_side_for_a_first_look(compared):
    *_, path, _ = compared
    views = blueprint_views(path)
    bounds = view_bounds(views)
    arenas = {name: b for name, b in bounds.items() if "arena" in name}
    assert sorted(arenas) == ["Go-Explore (live) · arena, +y up", "MADDPG · arena, +y up"]
    assert all(b["x_range"] == [-VIEW_BOUNDS_HALF, VIEW_BOUNDS_HALF] for b in arenas.values())
    collapsed, paused = rrb.components.PanelState.Collapsed.value, rrb.components.PlayState.Paused.value
    for panel in ("/blueprint_panel", "/selection_panel"):
        assert views[panel]["PanelBlueprint:state"] == [[collapsed]], panel
    assert views["/time_panel"]["TimePanelBlueprint:state"] == [[collapsed]]  # its play bar only
    assert views["/time_panel"]["TimePanelBlueprint:play_state"] == [[paused]]


def test_a_zoomed_out_view_per_arm_appears_only_when_an_agent_leaves_the_arenas_view(compared, tmp_path):
    scene, a, b, path, _ = compared
    names = list(view_bounds(blueprint_views(path)))
    far = dataclasses.replace(a[0], positions=a[0].positions.copy())
    far.positions[4, 0] = [6.0, -3.0]
    assert view_half(a + b, scene.n_agents) == VIEW_BOUNDS_HALF  # random play from these resets stays in view
    assert not any("zoomed out" in n for n in names)
    bounds = view_bounds(blueprint_views(write_comparison(tmp_path / "far.rrd", scene, {"MADDPG": [far, *a[1:]],
                                                                                        "Go-Explore (live)": b})))
    zoomed = {n: b for n, b in bounds.items() if "zoomed out" in n}
    assert len(zoomed) == 2 and all(b["x_range"][1] >= 6.0 for b in zoomed.values())
    # Zoomed out the agents are a few pixels apart: each zoomed-out view hides its arm's name labels (a smudge).
    hidden = unlabelled_agents(blueprint_views(tmp_path / "far.rrd"), scene)
    agents = scene.names[: scene.n_agents]
    assert hidden == {f"{label} · zoomed out, every frame": {f"{arm_root(label)}world/agents/{n}" for n in agents}
                      for label in ("MADDPG", "Go-Explore (live)")}


def test_episode_k_of_every_arm_starts_on_the_same_frame_when_lengths_differ(tmp_path):
    scene, a = arm(1, steps=10)
    _, b = arm(2, steps=6)
    temporal, _ = read(write_comparison(tmp_path / "lengths.rrd", scene, {"MADDPG": a, "Go-Explore": b}))
    agent = scene.names[0]
    long_, short = (temporal[f"/{root}world/agents/{agent}"]["global_step"] for root in ("maddpg/", "go_explore/"))
    assert long_ == list(range(33))  # 11 frames per episode, one after another
    assert short == [11 * k + t for k in range(3) for t in range(7)]  # 7 frames each, from the same starts
    ends = temporal["/catches/per_episode/go_explore"]["global_step"]
    assert ends == [6, 17, 28]  # the shorter arm's last frames


def test_arms_take_their_methods_colours_else_one_colour_each_by_position():
    assert label_colors(["MADDPG", "Go-Explore (live)"]) == {"MADDPG": method_color("MADDPG"),
                                                          "Go-Explore (live)": method_color("Go-Explore (live)")}
    labels = ["MADDPG", "Matched continuation"]  # the second names no method
    assert label_colors(labels) == dict(zip(labels, FALLBACK_COLORS))
    labels = ["Go-Explore (live)", "Go-Explore (live), prey never a driver"]  # one method's colour twice
    assert len(set(label_colors(labels).values())) == 2


@pytest.mark.parametrize("arms, message", [
    (lambda a, b: {"MADDPG": a}, "at least two arms"),
    (lambda a, b: {"MADDPG": a, "Go-Explore": b[:2]}, "different numbers of episodes"),
    (lambda a, b: {"MADDPG": a, "maddpg!": b}, "name the same entities"),
    (lambda a, b: {"MADDPG": a, "(!)": b}, "holds no letter or digit"),
    (lambda a, b: {"MADDPG": a, "Go-Explore": [b[1], b[0], b[2]]}, "episode 0 starts from reset seed 0"),
    (lambda a, b: {"MADDPG": a, "Go-Explore": [dataclasses.replace(t, seed=None) for t in b]}, "without a reset seed"),
    (lambda a, b: {"MADDPG": a, "Go-Explore": []}, "arm 'Go-Explore': traces is empty"),
])
def test_bad_arms_raise_one_clear_error_and_write_nothing(arms, message, tmp_path):
    scene, a = arm(1)
    _, b = arm(2)
    with pytest.raises(ValueError, match=message):
        write_comparison(tmp_path / "bad.rrd", scene, arms(a, b))
    assert not list(tmp_path.iterdir())


def test_out_of_view_reads_each_agents_share_of_frames_beyond_the_arenas_view(compared, tmp_path):
    from igx_lite.viz.comparison import out_of_view

    scene, a, b, path, _ = compared
    inside = dict.fromkeys(["predator 0", "predator 1", "predator 2", "prey"], 0.0)
    assert out_of_view(path, scene) == {"go_explore_live": inside, "maddpg": inside}  # random play stays in view
    far = dataclasses.replace(a[0], positions=a[0].positions.copy())
    far.positions[4:6, 2] = [0.2, -3.0]  # predator 2, two frames of 33 off the view
    shares = out_of_view(write_comparison(tmp_path / "far.rrd", scene, {"MADDPG": [far, *a[1:]], "Go-Explore (live)": b}), scene)
    assert shares["maddpg"]["predator 2"] == pytest.approx(2 / 33) and shares["maddpg"]["predator 0"] == 0.0
    assert set(shares["go_explore_live"].values()) == {0.0}
