"""The verdicts of experiments 1-3: is one column of a table above another, above random play, near the
paper? (notebooks 04-06; the tables and figures they judge are :mod:`igx_lite.experiments.report`'s).

The rule (notebook 04, section 6): a difference counts as *shown* when the two 95% t-intervals over seeds
lie apart (:func:`apart`); Welch's t-test (``scipy.stats.ttest_ind``) and a seed-by-seed count are printed
beside it, so that a reader sees how close a "not shown" came. Every verdict prints its evidence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from igx_lite.experiments.statistics import ci95, compare_seeds

WORDS = {1: "HIGHER", -1: "LOWER", 0: "NOT DISTINGUISHABLE"}
AGAINST_RANDOM = {1: "better than random", -1: "worse than random", 0: "not distinguishable from random"}


@dataclass(frozen=True)
class Verdict:
    """sign: +1 / -1 when the intervals lie apart (a above / below b), 0 when they overlap;
    lean: Welch's direction where p < 0.05, else 0; p: Welch's p-value."""

    sign: int
    lean: int
    p: float


def apart(m: float, h: float, low: float, high: float) -> int:
    """+1 if the interval ``m +/- h`` lies wholly above ``[low, high]``, -1 wholly below, 0 if they overlap
    (a single value is the interval ``[v, v]``)."""
    return 1 if m - h > high else -1 if m + h < low else 0


def judge(v: Verdict, expected: int) -> str:
    """What a verdict says of a claim that a's mean is above (expected = +1) or below (-1) b's."""
    if v.sign:
        return "SUPPORTED (difference shown)" if v.sign == expected else "CONTRADICTED (opposite difference shown)"
    text = "NOT SHOWN (intervals overlap)"
    if v.lean:
        text += f"; Welch's test alone (p = {v.p:.3f}) points {'the claimed' if v.lean == expected else 'the opposite'} way"
    return text


def compare_values(a_label, va, seeds_a, b_label, vb, seeds_b, what: str) -> Verdict:
    """Column a against column b on one measure; prints the evidence (means, intervals, Welch, seed by seed)."""
    va, vb = np.asarray(va, float), np.asarray(vb, float)
    (ma, ha), (mb, hb) = ci95(va), ci95(vb)
    p = stats.ttest_ind(va, vb, equal_var=False).pvalue
    by_seed = dict(zip(seeds_b, vb))
    pairs = [(x, by_seed[s]) for s, x in zip(seeds_a, va) if s in by_seed]
    sign = apart(ma, ha, mb - hb, mb + hb)
    if sign:
        word = f"{WORDS[sign]} (intervals apart"
    elif p < 0.05:  # the strict rule says no; say that the t-test alone would say yes
        word = f"{WORDS[0]} (intervals overlap, though Welch's test alone says {'higher' if ma > mb else 'lower'}"
    else:
        word = f"{WORDS[0]} (intervals overlap"
    print(f"   {what:9s} {a_label} {ma:8.2f} +/- {ha:6.2f} vs {b_label} {mb:8.2f} +/- {hb:6.2f}: {word}; "
          f"Welch p = {p:.3f}; {a_label} higher in {sum(x > y for x, y in pairs)} of {len(pairs)} seeds)")
    return Verdict(sign, int(np.sign(ma - mb)) if p < 0.05 else 0, float(p))


class Verdicts:
    """The verdict methods of :class:`igx_lite.experiments.report.Report`, which inherits them: they read what the
    report loaded (``exp``: the experiment's columns and the paper's numbers, ``groups``: one value per seed,
    ``random_play``, ``cross``, ``pairing``, ``paper_seconds``)."""

    def compare(self, a_label: str, b_label: str, role: str, key: str = "test") -> Verdict:
        """Column a against column b, for the prey or the predators; with the paper's direction when it has both."""
        a, b = self.groups[self.exp.columns[a_label]], self.groups[self.exp.columns[b_label]]
        verdict = compare_values(a_label, a[f"{key}_{role}"], a["seeds"], b_label, b[f"{key}_{role}"], b["seeds"], role)
        pa, pb = self.exp.paper[a_label], self.exp.paper[b_label]
        if pa and pb:
            k = 0 if role == "prey" else 1
            ours = np.mean(a[f"{key}_{role}"]) - np.mean(b[f"{key}_{role}"])
            print(f"   {'':9s} paper: {pa[k]:.2f} vs {pb[k]:.2f}; our means point the "
                  f"{'same' if np.sign(pa[k] - pb[k]) == np.sign(ours) else 'opposite'} way, and the difference is "
                  f"{'shown' if verdict.sign else 'not shown'}")
        return verdict

    def against_random(self, label: str, role: str, key: str = "test") -> int:
        """+1 if our interval lies above random play's, -1 below, 0 if they overlap."""
        group = self.exp.columns[label]
        m, h = ci95(self.groups[group][f"{key}_{role}"])
        r = self.random_play(group)["prey" if role == "prey" else "predator_each"]
        sign = apart(m, h, *r["ci95"])
        print(f"   {label:24s} {role:9s} ours {m:8.2f} +/- {h:6.2f}, random play {r['mean']:8.2f}: {AGAINST_RANDOM[sign]}")
        return sign

    def against_paper(self, label: str, role: str, key: str = "test") -> str | None:
        """Where the paper's single run falls: inside our 95% interval, inside the range of our seeds, or outside."""
        if self.exp.paper[label] is None:
            return None
        v = self.exp.paper[label][0 if role == "prey" else 1]
        values = self.groups[self.exp.columns[label]][f"{key}_{role}"]
        m, h = ci95(values)
        where = ("inside our interval" if m - h <= v <= m + h else
                 "outside our interval, inside the range of our seeds" if min(values) <= v <= max(values) else
                 "outside the range of our seeds")
        print(f"   {label:24s} {role:9s} paper {v:8.2f}; ours {m:8.2f} +/- {h:6.2f}, seeds {min(values):.2f} .. "
              f"{max(values):.2f}: {where}")
        return where

    def cross_verdicts(self) -> dict:
        """Cross-play against random play on the same seeds: trained predators' catches, the trained prey's penalty."""
        verdicts = {}
        for label, group in self.exp.columns.items():
            r = self.cross[group][0]["random_vs_random"]
            for role, name, key, better in (("predator", "trained_predators_vs_random_prey", "contacts_per_episode", 1),
                                            ("prey", "random_predators_vs_trained_prey", "prey_boundary_penalty", -1)):
                m, h = ci95(self.pairing(group, name, key))
                sign = apart(m, h, r[key], r[key])
                verdicts[(label, role)] = sign * better  # +1: better than random play at it
                what = ("contacts, trained predators vs random prey" if role == "predator"
                        else "penalty, trained prey among random predators")
                print(f"   {label:24s} {what:45s} {m:8.2f} +/- {h:6.2f} vs random {r[key]:7.2f}: "
                      f"{AGAINST_RANDOM[sign * better]}")
        return verdicts

    def seconds(self, a_label: str, b_label: str) -> Verdict:
        a, b = self.groups[self.exp.columns[a_label]], self.groups[self.exp.columns[b_label]]
        verdict = compare_values(a_label, a["train_seconds"], a["seeds"], b_label, b["train_seconds"], b["seeds"], "seconds")
        ps = self.paper_seconds
        print(f"   {'':9s} ratio of means {np.mean(a['train_seconds']) / np.mean(b['train_seconds']):.2f}"
              + (f"; paper {ps[a_label] / ps[b_label]:.2f}" if a_label in ps and b_label in ps else ""))
        return verdict

    def summary_lines(self, v_random: dict, v_cross: dict, v_paper: dict) -> list[str]:
        """The lines every experiment's verdict list ends with: random play, cross-play, the paper's numbers."""
        lines = []
        for word, s in (("better than", 1), ("worse than", -1), ("not distinguishable from", 0)):
            names = [f"{label} {role}" for (label, role), v in v_random.items() if v == s]
            lines.append(f"- {word} random play: {', '.join(names) if names else 'none'}")
        for word, s in (("better than", 1), ("worse than", -1)):
            names = [f"{label} {role}" for (label, role), v in v_cross.items() if v == s]
            lines.append(f"- cross-play, {word} random play at the same role: {', '.join(names) if names else 'none'}")
        inside = [f"{label} {role}" for (label, role), v in v_paper.items() if v == "inside our interval"]
        total = sum(v is not None for v in v_paper.values())
        lines.append(f"- the paper's numbers inside our 95% intervals: {', '.join(inside) if inside else 'none'} (of {total})")
        return lines

    def smallest_detectable(self, a_label: str, b_label: str, role: str = "prey") -> float:
        """The smallest difference of means this experiment's seeds detect with 80% power (Welch, alpha 0.05)."""
        a, b = self.groups[self.exp.columns[a_label]], self.groups[self.exp.columns[b_label]]
        return compare_seeds(a[f"test_{role}"], b[f"test_{role}"])["detectable"]  # at the pooled spread
