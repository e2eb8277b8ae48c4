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
