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
    # P(T > c) + P(T < -c) under noncentrality nc; P(T < -c | nc) is P(T > c | -nc), which scipy
    # evaluates where its cdf far in a tail returns NaN.
    return float(stats.nct.sf(critical, df, nc) + stats.nct.sf(critical, df, -nc))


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


def welch_interval(a, b, confidence: float = 0.95) -> tuple[float, float]:
    """The ``confidence`` interval of mean(a) - mean(b) that Welch's test implies (unequal variances;
    ``scipy.stats.ttest_ind(equal_var=False).confidence_interval``)."""
    test = stats.ttest_ind(np.asarray(a, dtype=float), np.asarray(b, dtype=float), equal_var=False)
    interval = test.confidence_interval(confidence)
    return float(interval.low), float(interval.high)


# -- experiment 4: aggregate measures with their uncertainty (Agarwal et al. 2021, one task) -------------
def iqm(x) -> float:
    """The interquartile mean: the mean of the middle 50% of the values (scipy's 25% trimmed mean)."""
    return float(stats.trim_mean(np.asarray(x, dtype=float), 0.25))


def bootstrap_ci(statistic, *samples, seed: int = 0, resamples: int = 10_000) -> tuple[float, float]:
    """A 95% percentile bootstrap interval of ``statistic(*samples)``, each sample resampled on its own
    (with one task, rliable's stratified bootstrap is this one), from ``scipy.stats.bootstrap``."""
    samples = tuple(np.asarray(s, dtype=float) for s in samples)
    if any(len(s) < 2 for s in samples) or all(np.ptp(s) == 0 for s in samples):
        value = float(statistic(*samples))
        return value, value
    result = stats.bootstrap(samples, statistic, n_resamples=resamples, confidence_level=0.95, method="percentile",
                             vectorized=False, paired=False, rng=np.random.default_rng(seed))
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def curve_band(values, seed: int = 0, resamples: int = 2_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mean over seeds of learning curves ``values`` (seeds, points), and a 95% percentile bootstrap
    interval of that mean at every point (``scipy.stats.bootstrap`` along the seeds, all points at once).
    With one seed, or where every seed agrees, the interval is the mean itself."""
    values = np.asarray(values, dtype=float)
    mean = values.mean(axis=0)
    if len(values) < 2:
        return mean, mean.copy(), mean.copy()
    spread = np.ptp(values, axis=0) > 0
    lo, hi = mean.copy(), mean.copy()
    if spread.any():
        result = stats.bootstrap((values[:, spread],), np.mean, axis=0, n_resamples=resamples,
                                 confidence_level=0.95, method="percentile", vectorized=True,
                                 rng=np.random.default_rng(seed))
        lo[spread], hi[spread] = result.confidence_interval.low, result.confidence_interval.high
    return mean, lo, hi


def probability_of_improvement(x, y) -> float:
    """P(X > Y) + P(X = Y) / 2 for a random seed of each arm: the Mann-Whitney U statistic over n m
    (Agarwal et al. 2021's probability of improvement, for one task)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return float(stats.mannwhitneyu(x, y).statistic / (len(x) * len(y)))


def ci95(values) -> tuple[float, float]:
    """Mean and half-width of a 95% confidence interval of the mean (Student's t over seeds)."""
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return float(x.mean()), float("nan")
    return float(x.mean()), float(stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))


def t_interval(values, confidence: float = 0.95) -> tuple[float, float]:
    """The ``confidence`` interval of the mean of ``values`` (Student's t on n - 1 degrees of freedom,
    ``scipy.stats.t.interval``): the interval whose overlap decides "shown" in notebooks 04-06."""
    x = np.asarray(values, dtype=float)
    low, high = stats.t.interval(confidence, len(x) - 1, loc=x.mean(), scale=x.std(ddof=1) / math.sqrt(len(x)))
    return float(low), float(high)
