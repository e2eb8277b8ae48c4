"""Comparing two groups of seeds, and what a comparison could have seen (notebooks 04-06).

Everything here is scipy's: Welch's t-test (``scipy.stats.ttest_ind(equal_var=False)``) and, for
the power of a two-sided two-sample t-test, the noncentral t distribution (``scipy.stats.nct``),
solved for the effect with ``scipy.optimize.brentq``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, stats


def power_two_sample(difference: float, sd: float, n_a: int, n_b: int, alpha: float = 0.05) -> float:
    """The probability that a two-sided two-sample t-test at ``alpha`` rejects when the true difference
    of means is ``difference`` and both groups have standard deviation ``sd``."""
    df = n_a + n_b - 2
    nc = difference / (sd * math.sqrt(1 / n_a + 1 / n_b))
    critical = stats.t.ppf(1 - alpha / 2, df)
    return float(stats.nct.sf(critical, df, nc) + stats.nct.cdf(-critical, df, nc))


def smallest_detectable_difference(sd: float, n_a: int, n_b: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """The difference of means a two-sided two-sample t-test at ``alpha`` detects with probability
    ``power``, for groups of ``n_a`` and ``n_b`` seeds with standard deviation ``sd`` (NaN if sd is 0 or
    not finite, or a group has fewer than 2 seeds)."""
    if n_a < 2 or n_b < 2 or not np.isfinite(sd) or sd <= 0:
        return float("nan")
    high = sd
    while power_two_sample(high, sd, n_a, n_b, alpha) < power:
        high *= 2
    return float(optimize.brentq(lambda d: power_two_sample(d, sd, n_a, n_b, alpha) - power, 0.0, high, xtol=1e-9 * sd))


def compare_seeds(a, b, alpha: float = 0.05, power: float = 0.8) -> dict:
    """Two groups of per-seed values: means, Welch's test, and the smallest difference detectable with
    ``power`` at the pooled standard deviation (the spread the data showed)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    test = stats.ttest_ind(a, b, equal_var=False)
    pooled = math.sqrt(((len(a) - 1) * a.var(ddof=1) + (len(b) - 1) * b.var(ddof=1)) / (len(a) + len(b) - 2))
    return {"mean_a": float(a.mean()), "mean_b": float(b.mean()), "difference": float(a.mean() - b.mean()),
            "p": float(test.pvalue), "pooled_sd": pooled,
            "detectable": smallest_detectable_difference(pooled, len(a), len(b), alpha, power)}
