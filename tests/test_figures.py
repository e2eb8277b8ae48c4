"""The figures' plumbing: one palette, smoothed curves and bootstrap bands over seeds."""

import numpy as np
import pytest

from igx_lite.experiments.figures import smooth
from igx_lite.experiments.statistics import curve_band
from igx_lite.viz.palette import METHOD_COLORS, agent_colors, method_color, method_of, role_names


def test_every_label_of_the_experiments_has_its_methods_colour_and_variants_a_shade_of_it():
    from igx_lite.experiments.exp4 import ARMS
    from igx_lite.experiments.paper import EXPERIMENTS

    labels = {label for e in EXPERIMENTS.values() for label in e.columns} | {arm.label for arm in ARMS}
    for label in labels:
        assert method_color(label) is not None
    assert method_color("ICM") == METHOD_COLORS["icm"] == method_color("ICM (long)")
    assert method_of("I-Go-Explore (short)") == "igx" and method_of("Go-Explore (live)") == "ge"
    variants = [method_color(x) for x in ("I-Go-Explore", "I-Go-Explore (short)", "I-Go-Explore (paper)")]
    assert len(set(variants)) == 3, "a variant must stay apart from its method"
    with pytest.raises(ValueError, match="names no method"):
        method_of("PPO")


def test_agents_have_one_colour_each_and_their_role_names():
    assert role_names(3, 4) == ["predator 0", "predator 1", "predator 2", "prey"]
    assert role_names(1, 3) == ["predator 0", "prey 0", "prey 1"]
    colors = agent_colors(3, 4)
    assert colors.shape == (4, 3) and len({tuple(c) for c in colors}) == 4


def test_smoothing_is_a_centred_moving_mean_that_shrinks_at_the_ends():
    assert np.allclose(smooth(np.arange(7.0), points=5), [1, 1.5, 2, 3, 4, 4.5, 5])
    assert np.allclose(smooth(np.array([[1.0, 3.0]]), points=5), [[2, 2]])  # fewer points than the window
    assert np.allclose(smooth(np.arange(4.0), points=1), np.arange(4.0))


def test_the_band_is_a_bootstrap_interval_of_the_mean_over_seeds():
    rng = np.random.default_rng(0)
    values = rng.normal(loc=[0.0, 10.0, 20.0], scale=1.0, size=(30, 3))
    mean, lo, hi = curve_band(values)
    assert np.allclose(mean, values.mean(axis=0))
    assert np.all(lo < mean) and np.all(mean < hi)
    # About two standard errors either side, far narrower than the seeds' own spread.
    assert np.allclose(hi - lo, 2 * 1.96 / np.sqrt(30), rtol=0.35)
    same, lo1, hi1 = curve_band(np.ones((5, 2)))  # every seed agrees: no band
    assert np.array_equal(lo1, same) and np.array_equal(hi1, same)
    one, lo2, hi2 = curve_band(values[:1])  # one seed: no band
    assert np.array_equal(lo2, one) and np.array_equal(hi2, one)
