"""The tables of experiments 1-3: the paper's numbers beside ours, mean and 95% interval over seeds, and
the exploration diagnostics (what ``results.md`` holds, and ``results.json``'s groups)."""

from __future__ import annotations

import numpy as np

from igx_lite.experiments.paper import EXPERIMENTS
from igx_lite.experiments.statistics import ci95
from igx_lite.lab.files import read_json
from igx_lite.lab.run_folder import TESTS, read_metrics
from igx_lite.lab.sweep import RunSpec


TABLE_KEYS = {
    "test": "the test episodes (training observations, greedy actions)",
    "test_full": "the test episodes under full observability (sampled actions)",
    "test_full_greedy": "the test episodes under full observability (greedy actions)",
    "train": "the training episodes (sampled actions)",
}
"""Which returns a table shows: key (results.json's ``<key>_prey``, ``<key>_predator``) -> words."""
SETTING_KEYS = {"test_full": "full_view_sampled", "test_full_greedy": "full_view_greedy"}


def exploration_row(summary: dict) -> dict:
    """One run's exploration diagnostics, by role (means over predators; the prey), from its summary."""
    e, row = summary["exploration"], {}
    for source in ("episode", "explore"):
        if source not in e:
            continue
        inside = e[source]["inside"]
        row[f"inside_{source}_predator"] = float(np.mean([v for k, v in inside.items() if k.startswith("adversary")]))
        row[f"inside_{source}_prey"] = float(np.mean([v for k, v in inside.items() if k.startswith("agent")]))
        row[f"contacts_per_1000_{source}"] = e[source]["contacts_per_1000"]
    for key in ("intrinsic_ratio", "intrinsic_ratio_last_fifth"):
        for role, prefix in (("predator", "adversary"), ("prey", "agent")):
            values = [v for k, v in e[key].items() if k.startswith(prefix) and v is not None]
            if values:  # none: no curiosity, or no extrinsic reward to compare with
                row[f"{key}_{role}"] = float(np.mean(values))
    return row


def group_results(specs: list[RunSpec], summaries: list[dict]) -> dict:
    """Per group: every seed's test returns (in every test setting its ``tests.json`` holds), training-time
    mean returns, the wall time and, for runs that recorded them, the exploration diagnostics. Reads only."""
    groups: dict = {}
    for spec, s in zip(specs, summaries):
        rows = read_metrics(spec.out)
        train = {k: float(np.mean([r[f"train_return_{k}"] for r in rows])) for k in s["test"]["per_agent"]}
        g = groups.setdefault(spec.out.parent.name, {"seeds": [], "test_prey": [], "test_predator": [],
                                                     "train_prey": [], "train_predator": [], "train_seconds": []})
        g["seeds"].append(s["seed"])
        g["test_prey"].append(s["test"]["prey"])
        g["test_predator"].append(float(np.mean(s["test"]["predator_each"])))
        g["train_prey"].append(float(np.mean([v for k, v in train.items() if k.startswith("agent")])))
        g["train_predator"].append(float(np.mean([v for k, v in train.items() if k.startswith("adversary")])))
        g["train_seconds"].append(s["train_seconds"])
        tested = read_json(spec.out / TESTS, dict, "delete it: reproduce tests the run again") if (spec.out / TESTS).exists() else {}
        settings = tested.get("settings", {})
        for key, setting in SETTING_KEYS.items():  # runs not yet tested in a setting leave its columns out
            if setting in settings:
                g.setdefault(f"{key}_prey", []).append(settings[setting]["prey"])
                g.setdefault(f"{key}_predator", []).append(float(np.mean(settings[setting]["predator_each"])))
        if "exploration" in s:
            for k, v in exploration_row(s).items():
                g.setdefault(f"exploration_{k}", []).append(v)
    return groups


def format_table(name: str, groups: dict, key: str = "test") -> str:
    """The paper's table beside ours: mean [95% CI] over seeds, prey and each predator (``key``: TABLE_KEYS)."""
    exp = EXPERIMENTS[name]
    lines = [f"{name}: mean episode return over {TABLE_KEYS[key]}, mean +/- 95% CI over seeds",
             f"  {'':24s} {'prey (paper)':>13s} {'prey (ours)':>20s} {'predator (paper)':>17s} "
             f"{'predator (ours)':>18s} {'s / run':>8s} seeds"]
    for label, group in exp.columns.items():
        g = groups[group]
        paper = exp.paper.get(label)
        if f"{key}_prey" not in g:  # results merged from a folder written before this setting was tabled
            lines.append(f"  {label:24s} (not tested in this setting: run reproduce again)")
            continue
        prey, pred = ci95(g[f"{key}_prey"]), ci95(g[f"{key}_predator"])
        paper_prey, paper_pred = (f"{paper[0]:13.2f}", f"{paper[1]:17.2f}") if paper else (" " * 13, " " * 17)
        lines.append(
            f"  {label:24s} {paper_prey} {prey[0]:11.2f} +/- {prey[1]:6.2f} "
            f"{paper_pred} {pred[0]:9.2f} +/- {pred[1]:5.2f} "
            f"{np.mean(g['train_seconds']):8.1f} {len(g['seeds'])}")
    return "\n".join(lines)


def format_exploration(name: str, groups: dict) -> str:
    """Where each column's stored transitions ended and how loud its curiosity was (means over seeds);
    empty when no run of the experiment recorded the diagnostics."""
    exp = EXPERIMENTS[name]
    cols = [("inside_episode_predator", "in, ep, pred"), ("inside_episode_prey", "in, ep, prey"),
            ("inside_explore_predator", "in, ex, pred"), ("inside_explore_prey", "in, ex, prey"),
            ("contacts_per_1000_episode", "contacts/1k ep"), ("contacts_per_1000_explore", "contacts/1k ex"),
            ("intrinsic_ratio_predator", "ratio pred"), ("intrinsic_ratio_prey", "ratio prey"),
            ("intrinsic_ratio_last_fifth_predator", "ratio pred, last 1/5")]
    rows = [(label, groups[g]) for label, g in exp.columns.items() if f"exploration_{cols[0][0]}" in groups[g]]
    if not rows:
        return ""
    lines = [f"{name}: exploration diagnostics, mean over seeds (in: fraction of stored transitions ending inside "
             "the arena; ep: the policy's episodes; ex: exploration phases; ratio: intrinsic / |extrinsic| reward)",
             f"  {'':24s} " + " ".join(f"{h:>14s}" for _, h in cols)]
    for label, g in rows:
        cells = []
        for key, _ in cols:
            values = g.get(f"exploration_{key}")  # a mean over the seeds that have it
            cells.append(f"{np.mean(values):14.3f}" if values else f"{'':>14s}")
        lines.append(f"  {label:24s} " + " ".join(cells))
    return "\n".join(lines)


def experiment_text(name: str, groups: dict) -> str:
    """Every table of one experiment, as results.md holds them."""
    parts = [format_table(name, groups, key) for key in TABLE_KEYS]
    exploration = format_exploration(name, groups)
    return "\n\n".join(parts + ([exploration] if exploration else []))
