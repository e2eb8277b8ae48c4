"""Checks for notebook 07's exercises: numbers computed by hand from an experiment's committed runs (the
runs' own ``summary.json`` files), checked against :mod:`igx_lite.experiments.statistics`, whose functions
refuse to run inside the checks. Reported as :mod:`igx_lite.course.exercises` reports: one line when right,
an ``AssertionError`` naming what is wrong, "not written yet" for a stub."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from unittest import mock

import numpy as np
from scipy import stats

from igx_lite.course.exercise_tools import NOT_WRITTEN, CheckFailed, ShortcutError, call, correct
from igx_lite.experiments import statistics
from igx_lite.experiments.exp4 import ARMS


def _exp4_catches(data) -> dict[str, list[float]]:
    """Catches per test episode of every committed seed of experiment 4, by arm, from the runs' own summaries."""
    folder = Path(data) / "exp4"
    return {arm.label: [json.loads(p.read_text())["test"]["contacts_per_episode"]
                        for p in sorted(folder.glob(f"{arm.folder}/seed_*/summary.json"))] for arm in ARMS}


def _statistics_blocked(name: str, *functions: str) -> contextlib.ExitStack:
    """A context in which ``igx_lite.experiments.statistics``'s ``functions`` (the exercise's answers) refuse."""
    stack = contextlib.ExitStack()
    for f in functions:
        refusal = ShortcutError(f"{name}: it calls igx_lite.experiments.statistics.{f}, the kit's own answer (what "
                                "the check compares with): write it yourself, with numpy or scipy.stats")
        stack.enter_context(mock.patch.object(statistics, f, side_effect=refusal))
    return stack


def check_welch_p(welch_p, data) -> bool:
    """``welch_p(a, b) -> float``: the two-sided p-value of Welch's t-test of two groups of per-seed values,
    checked on experiment 4's committed runs (``data``: the repository's ``data/``), two pairs of arms."""
    name = "welch_p"
    catches = _exp4_catches(data)
    pairs = [("Go-Explore (live)", "MADDPG"), ("I-Go-Explore (live)", "ICM (live)")]
    for a, b in pairs:
        with _statistics_blocked(name, "compare_seeds", "welch_interval"):
            got = call(name, welch_p, list(catches[a]), list(catches[b]))
        if got is NOT_WRITTEN:
            return False
        expected = statistics.compare_seeds(catches[a], catches[b])["p"]
        x, y = np.asarray(catches[a]), np.asarray(catches[b])
        hints = [
            ("this is Student's test with pooled variances: Welch's does not assume equal variances "
             "(scipy.stats.ttest_ind(..., equal_var=False))", stats.ttest_ind(x, y).pvalue),
            ("this is a one-sided p-value: the question is two-sided (a difference either way)",
             stats.ttest_ind(x, y, equal_var=False, alternative="greater").pvalue),
        ]
        if not isinstance(got, (float, int, np.floating)) or not np.isfinite(got):
            raise CheckFailed(f"{name}: wrong type: expected one finite number, got {got!r}")
        if not np.isclose(got, expected, rtol=1e-6, atol=1e-12):
            cause = next((c for c, h in hints if np.isclose(got, h, rtol=1e-6, atol=1e-12)), None)
            raise CheckFailed(f"{name}: wrong value for {a} against {b} ({len(x)} and {len(y)} seeds): got {got:.6g}, "
                                 f"expected {expected:.6g}" + (f".\n  Likely cause: {cause}" if cause else ""))
    return correct(name, f"Welch's p matches the kit's on experiment 4's committed runs, {len(pairs)} pairs of arms",
                   welch_p)


def check_iqm(iqm, data) -> bool:
    """``iqm(values) -> float``: the interquartile mean, the mean of the middle half (a 25% trimmed mean),
    checked on every arm of experiment 4's committed runs and on a group whose size is not a multiple of 4."""
    name = "iqm"
    groups = dict(_exp4_catches(data))
    groups["MADDPG, its first 13 seeds"] = groups["MADDPG"][:13]
    for label, values in groups.items():
        with _statistics_blocked(name, "iqm"):
            got = call(name, iqm, list(values))
        if got is NOT_WRITTEN:
            return False
        expected = statistics.iqm(values)
        x = np.sort(np.asarray(values, dtype=float))
        q = len(x) // 4
        hints = [("this is the mean of all the values: the IQM drops the lowest and the highest quarter", x.mean()),
                 ("this is the median: the IQM is the mean of the middle half", float(np.median(x))),
                 ("the middle half must be of the *sorted* values", np.asarray(values, dtype=float)[q: len(x) - q].mean())]
        if not isinstance(got, (float, int, np.floating)) or not np.isfinite(got):
            raise CheckFailed(f"{name}: wrong type: expected one finite number, got {got!r}")
        if not np.isclose(got, expected, rtol=1e-9, atol=1e-12):
            cause = next((c for c, h in hints if np.isclose(got, h, rtol=1e-9)), None)
            raise CheckFailed(f"{name}: wrong value for {label} ({len(x)} seeds): got {got:.6g}, expected "
                                 f"{expected:.6g} (scipy.stats.trim_mean(values, 0.25))"
                                 + (f".\n  Likely cause: {cause}" if cause else ""))
    return correct(name, f"the IQM matches the kit's on {len(groups)} groups of experiment 4's seeds", iqm)


def _exp1_prey_returns(data, group: str) -> list[float]:
    """The prey's test return of every committed seed of experiment 1's ``group`` (default regime)."""
    return [json.loads(p.read_text())["test"]["prey"]
            for p in sorted((Path(data) / "default" / group).glob("seed_*/summary.json"))]


def _pooled_sd(a, b) -> float:
    return statistics.compare_seeds(a, b)["pooled_sd"]


def check_smallest_detectable(smallest_detectable, data) -> bool:
    """``smallest_detectable(sd, n_a, n_b, alpha, power) -> float``: the difference of means that a two-sided
    two-sample t-test at ``alpha`` detects with probability ``power`` (notebook 04, section 7), checked at the
    spreads of the committed runs: experiment 1's prey (5 seeds a side), the same with 5 and 3 seeds at
    another alpha and power, and experiment 4's catches (30 a side)."""
    name = "smallest_detectable"
    igx, icm = _exp1_prey_returns(data, "long_igx50"), _exp1_prey_returns(data, "long_icm")
    exp4 = _exp4_catches(data)
    cases = [("experiment 1's prey, I-Go-Explore against ICM", _pooled_sd(igx, icm), len(igx), len(icm), 0.05, 0.8),
             ("the same spread, 5 and 3 seeds, alpha 0.01, power 0.9", _pooled_sd(igx, icm), 5, 3, 0.01, 0.9),
             ("experiment 4's catches, Go-Explore (live) against MADDPG",
              _pooled_sd(exp4["Go-Explore (live)"], exp4["MADDPG"]), 30, 30, 0.05, 0.8)]
    for label, sd, n_a, n_b, alpha, power in cases:
        with _statistics_blocked(name, "smallest_detectable_difference", "power_two_sample", "compare_seeds"):
            got = call(name, smallest_detectable, sd, n_a, n_b, alpha, power)
        if got is NOT_WRITTEN:
            return False
        expected = statistics.smallest_detectable_difference(sd, n_a, n_b, alpha, power)
        se = sd * np.sqrt(1 / n_a + 1 / n_b)
        df = n_a + n_b - 2
        hints = [
            ("this is the normal approximation, (z_{1-alpha/2} + z_power) * sd * sqrt(1/n_a + 1/n_b): at a few seeds "
             "the t distribution's heavier tails need a larger difference (scipy.stats.nct, df = n_a + n_b - 2)",
             (stats.norm.ppf(1 - alpha / 2) + stats.norm.ppf(power)) * se),
            ("this uses the central t twice, (t_{1-alpha/2} + t_power) * se: power comes from the noncentral t "
             "(scipy.stats.nct with noncentrality d / se)", (stats.t.ppf(1 - alpha / 2, df) + stats.t.ppf(power, df)) * se),
            ("this is the one-sided test (alpha not halved): the question is a difference either way",
             _solve_power(lambda d: stats.nct.sf(stats.t.ppf(1 - alpha, df), df, d / se), power, sd)),
            ("sd * sqrt(1/n_a + 1/n_b) is the standard error of the difference; is sd used as the standard error, or "
             "sqrt(1/n) for both groups?", _solve_power(lambda d: stats.nct.sf(stats.t.ppf(1 - alpha / 2, df), df, d / sd)
                                                        + stats.nct.sf(stats.t.ppf(1 - alpha / 2, df), df, -d / sd), power, sd)),
            ("is alpha or power written in as a number (0.05, 0.8) instead of read from the arguments?",
             statistics.smallest_detectable_difference(sd, n_a, n_b)),
            ("are the group sizes written in as numbers instead of read from n_a and n_b?",
             statistics.smallest_detectable_difference(sd, 5, 5, alpha, power)),
        ]
        if not isinstance(got, (float, int, np.floating)) or not np.isfinite(got):
            raise CheckFailed(f"{name}: wrong type: expected one finite number, got {got!r}")
        if not np.isclose(got, expected, rtol=1e-5):
            cause = next((c for c, h in hints if np.isfinite(h) and np.isclose(got, h, rtol=1e-4)), None)
            raise CheckFailed(f"{name}: wrong value for {label} (sd {sd:.4g}, {n_a} and {n_b} seeds, alpha {alpha}, "
                              f"power {power}): got {got:.6g}, expected {expected:.6g}"
                              + (f".\n  Likely cause: {cause}" if cause else ""))
    return correct(name, f"the smallest detectable difference matches the kit's in {len(cases)} cases from the "
                   "committed runs", smallest_detectable)


def _solve_power(power_of, power: float, sd: float) -> float:
    """The d at which ``power_of(d)`` reaches ``power`` (for a hint: a typical mistake's answer)."""
    from scipy import optimize

    high = sd
    while power_of(high) < power:
        high *= 2
    return float(optimize.brentq(lambda d: power_of(d) - power, 0.0, high))
