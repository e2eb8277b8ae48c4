"""Experiment 4's results as notebook 07 shows them, read from ``data/exp4``: whether the sweep is complete,
the per-seed figure and five lines computed from ``results.json``. Nothing is shown before all runs are in."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from igx_lite.lab.files import read_json
from igx_lite.lab.provenance import commits_text
from igx_lite.viz.palette import label_colors


def exp4_status(data: str | Path) -> tuple[dict, dict | None, bool]:
    """Experiment 4's :func:`arms_status`."""
    from igx_lite.experiments.exp4 import ARMS, SEEDS

    return arms_status(data, "exp4", ARMS, range(SEEDS))


def arms_status(data: str | Path, name: str, arms, seeds: range) -> tuple[dict, dict | None, bool]:
    """Finished runs per arm of experiment ``name`` (run seeds ``seeds``), the sweep's results.json (None before
    the sweep's end), and whether the experiment is complete: every arm at all its seeds. Outcomes are shown
    only when it is."""
    folder = Path(data) / name
    done = {arm.label: sum((folder / arm.folder / f"seed_{s}" / "summary.json").exists() for s in seeds)
            for arm in arms}
    record = read_json(folder / "results.json", dict, f"delete it and run `python -m igx_lite reproduce {name}`") \
        if (folder / "results.json").exists() else None
    complete = (record is not None and not record["smoke"] and record["seeds"] == len(seeds)
                and all(v == len(seeds) for v in done.values()))
    return done, record, complete


def plot_exp4(record: dict):
    """Per-seed dots with each arm's IQM and its bootstrap interval; evaluation curves with bootstrap bands."""
    from igx_lite.experiments.statistics import curve_band

    labels = list(record["measures"])
    colors = label_colors(labels)
    fig, axes = plt.subplots(1, 2, figsize=(13, 4))
    rng = np.random.default_rng(0)  # horizontal jitter only
    for x, label in enumerate(labels):
        values = [m["test_contacts"] for m in record["measures"][label]]
        s = record["analysis"]["arms"][label]
        axes[0].scatter(x + rng.uniform(-0.2, 0.2, len(values)), values, s=12, alpha=0.6, color=colors[label])
        axes[0].errorbar(x, s["iqm"], yerr=[[s["iqm"] - s["iqm_ci"][0]], [s["iqm_ci"][1] - s["iqm"]]], fmt="D",
                         color="black", capsize=4)
        curves = np.array([m["curve"] for m in record["measures"][label]])  # (seeds, evaluations)
        episodes = record["measures"][label][0]["curve_episodes"]
        mean, low, high = curve_band(curves)  # over seeds: the mean and a 95% bootstrap interval at each point
        axes[1].plot(episodes, mean, color=colors[label], lw=1.2, label=label)
        axes[1].fill_between(episodes, low, high, color=colors[label], alpha=0.15, lw=0)
    axes[0].set_xticks(range(len(labels)), [lb.replace(" (", "\n(") for lb in labels], fontsize=8)
    axes[0].set(title="catches per test episode: one dot per seed; IQM with 95% bootstrap CI", ylabel="catches per episode")
    axes[1].set(title="evaluation during training: mean over seeds, 95% bootstrap band", xlabel="training episode",
                ylabel="catches per evaluation episode")
    axes[1].legend(fontsize=7)
    for ax in axes:
        ax.title.set_fontsize(9)
    fig.suptitle(f"experiment {record.get('experiment', 'exp4')[3:]}, {record['seeds']} seeds per arm{' (smoke: meaningless numbers)' if record['smoke'] else ''}; "
                 f"`{record['provenance']['command']}`; {record['provenance']['machine']['cpu']}", fontsize=9)
    fig.tight_layout()
    return fig


def exp4_conclusion(record: dict) -> str:
    """Five lines computed from the results: the question, the primary verdict, its size, the secondaries."""
    a = record["analysis"]
    p, arms = a["primary"], a["arms"]
    shown = [f"{s['a']} vs {s['b']} on {s['measure']} ({s['difference']:+.2f}, Holm p = {s['p_holm']:.3f})"
             for s in a["secondary"] if np.isfinite(s["p_holm"]) and s["p_holm"] < 0.05]
    smoke = "SMOKE RUN (make test): tiny runs, the numbers mean nothing.\n" if record["smoke"] else ""
    return smoke + "\n".join([
        f"What we found ({record['seeds']} seeds per arm, {record['episodes']} episodes per run, a frozen prey):",
        f"1. Primary, {p['a']} against {p['b']}: {arms[p['a']]['mean']:.2f} against {arms[p['b']]['mean']:.2f} "
        f"catches per test episode, a difference of {p['difference']:+.2f} (Welch p = {p['p']:.4f}): {p['verdict']}.",
        f"2. The smallest difference these seeds detect with 80% power: {p['detectable']:.2f} catches per episode.",
        f"3. Probability that a seed of {p['a']} catches more than one of {p['b']}: {p['poi']:.2f} "
        f"[{p['poi_ci'][0]:.2f}, {p['poi_ci'][1]:.2f}] (0.5: no difference).",
        f"4. Secondary comparisons significant after Holm's correction: {'; '.join(shown) if shown else 'none'} "
        f"(of {len(a['secondary'])}).",
        "5. IQM of catches per test episode [95% bootstrap CI]: "
        + "; ".join(f"{label} {s['iqm']:.2f} [{s['iqm_ci'][0]:.2f}, {s['iqm_ci'][1]:.2f}]" for label, s in arms.items()) + "."])


COLLAPSE_WINDOW = 5
"""Evaluations averaged when a curve's peak and end are compared (:func:`learned_then_collapsed`)."""
COLLAPSE_PEAK = 10.0
"""A run *learned* when some COLLAPSE_WINDOW evaluations averaged at least this many catches per episode..."""
COLLAPSE_SHARE = 0.5
"""...and *collapsed* when its last COLLAPSE_WINDOW evaluations average less than this share of that peak."""


def learned_then_collapsed(curve) -> bool:
    """Whether an evaluation curve (catches per evaluation episode) rose to a peak and fell back below half of it."""
    x = np.asarray(curve, dtype=float)
    if len(x) < COLLAPSE_WINDOW:
        return False
    means = np.convolve(x, np.ones(COLLAPSE_WINDOW) / COLLAPSE_WINDOW, mode="valid")
    return bool(means.max() >= COLLAPSE_PEAK and means[-1] < COLLAPSE_SHARE * means.max())


def interval_reading(low: float, high: float) -> str:
    """What a 95% interval [low, high] for a difference a - b (catches per episode) rules out, in words."""
    if low > 0:
        return f"a gain of {low:.1f} to {high:.1f} catches per episode; it rules out a difference of zero and any loss"
    if high < 0:
        return f"a loss of {-high:.1f} to {-low:.1f} catches per episode; it rules out a difference of zero and any gain"
    return f"it rules out a gain larger than {high:.1f} and a loss larger than {-low:.1f} catches per episode"


def phase_contents(summaries: list[dict]) -> dict[str, float]:
    """What one arm's exploration phases held, from its runs' summaries, each a mean over the runs: the phase
    transitions a run added (``explore_steps``), the share of phase steps in which a predator was inside the arena
    (each run's mean over its predators, ``exploration.explore.inside``), and the contacts per 1,000 phase steps."""
    phases = [s["exploration"]["explore"] for s in summaries]
    return {"transitions": float(np.mean([s["explore_steps"] for s in summaries])),
            "inside": float(np.mean([np.mean([v for k, v in e["inside"].items() if k.startswith("adversary")])
                                     for e in phases])),
            "contacts_per_1000": float(np.mean([e["contacts_per_1000"] for e in phases]))}


def exp4_reading(record: dict, data: str | Path, arms=None, name: str = "exp4") -> str:
    """What an experiment's arms can and cannot show, computed from ``results.json`` and the runs' summaries in
    ``data/name``: the primary comparison's interval, the data each arm learnt from, what the phases met, who
    drove them, and whether curiosity's harm follows its dose. Written after the results (not part of the
    design). ``arms``: the experiment's (experiment 4's ARMS by default; experiment 5 passes its own)."""
    from scipy import stats

    from igx_lite.experiments.exp4 import ARMS, arm_config
    from igx_lite.experiments.statistics import welch_interval

    arms = ARMS if arms is None else arms

    measures, p = record["measures"], record["analysis"]["primary"]
    catches = {label: [m["test_contacts"] for m in runs] for label, runs in measures.items()}
    low, high = welch_interval(catches[p["a"]], catches[p["b"]])
    lines = [f"1. Primary, {p['a']} minus {p['b']}: {p['difference']:+.2f} catches per test episode, 95% interval "
             f"(Welch) [{low:+.2f}, {high:+.2f}]: {interval_reading(low, high)}."]
    folder = Path(data) / name
    rows = []
    for arm in arms:
        summaries = [read_json(folder / arm.folder / f"seed_{m['seed']}" / "summary.json") for m in measures[arm.label]]
        stored = np.mean([s["env_steps"] + s["explore_steps"] for s in summaries])
        updates = np.mean([s["updates"] for s in summaries])
        episodes = [s["exploration"]["episode"] for s in summaries]
        phases = phase_contents(summaries) if any("explore" in s["exploration"] for s in summaries) else None
        met = (f"phases: predators inside the arena {phases['inside']:.0%} of phase steps, "
               f"{phases['contacts_per_1000']:.1f} contacts per 1,000 phase steps" if phases else "no phases")
        g = arm_config(arm, 0).goexplore
        prey = ("" if arm.method not in ("ge", "igx") else
                "; the prey acts at random in every phase" if g.explore_policy == "random" else
                "; the prey drives, and acts at random, in 1 of 4 phases" if g.driver == "round_robin" else
                "; the prey never drives, it plays its frozen policy in every phase" if g.driver == "predators" else "")
        start = "; phases start where the episode ended" if arm.method in ("ge", "igx") and g.start == "episode_end" else ""
        rows.append(f"   {arm.label}: {stored:,.0f} transitions learnt from, {updates:,.0f} gradient steps; episodes: "
                    f"{np.mean([e['contacts_per_1000'] for e in episodes]):.1f} contacts per 1,000 steps; {met}{prey}{start}")
    lines.append("2. What each arm learnt from, and what its phases met (means over seeds):")
    lines += rows
    curious = [label for label in measures if "ICM" in label]
    for label in curious:
        runs = measures[label]
        summaries = [read_json(folder / next(a.folder for a in arms if a.label == label) / f"seed_{m['seed']}" / "summary.json")
                     for m in runs]
        ratios = [[v for k, v in s["exploration"]["intrinsic_ratio"].items() if k.startswith("adversary") and v is not None]
                  for s in summaries]  # none where a run met no extrinsic reward to compare with
        pairs = [(np.mean(r), m["test_contacts"]) for r, m in zip(ratios, runs) if r]
        rho, rho_p = stats.spearmanr(*zip(*pairs)) if len(pairs) > 2 else (np.nan, np.nan)
        collapsed = sum(learned_then_collapsed(m["curve"]) for m in runs)
        plain = sum(learned_then_collapsed(m["curve"]) for m in measures["MADDPG"])
        lines.append(f"3. {label}: the predators' intrinsic ratio against their test catches, across {len(pairs)} seeds: "
                     f"Spearman rho = {rho:+.2f} (p = {rho_p:.2f}); {collapsed} of {len(runs)} seeds learned and "
                     f"collapsed (a {COLLAPSE_WINDOW}-evaluation mean of at least {COLLAPSE_PEAK:g} catches, ending below "
                     f"{COLLAPSE_SHARE:.0%} of it), against {plain} of {len(measures['MADDPG'])} of MADDPG's.")
    return "\n".join(lines)


README_START = "<!-- exp4 state: written by igx_lite.experiments.exp4_report.readme_block from data/exp4 -->"
README_END = "<!-- /exp4 state -->"


def reproduction_reading(first: dict, second: dict, alpha: float = 0.05) -> str:
    """Two ``results.json`` of one experiment of arms, the same runs trained from empty folders on two machines.

    A run's numbers depart between two kinds of CPU in the last bits, and training makes the departure
    grow (``data/exp4/recheck_other_cpu.txt``): the second sweep is a new draw of the same seeds, not a copy.
    Nor is it an independent draw: a seed's run starts from the same weights and plays the same episode
    seeds on both machines. So this asks what a replication asks, and how alike the seeds stayed: the primary
    comparison and its verdict on each machine, the secondary comparisons each found, each arm's mean on
    each with the difference's 95% interval (Welch, as if the draws were independent), Holm-corrected across
    the arms (statsmodels), and the smallest difference it could detect; then, seed by seed, the rank
    correlation of a seed's catches on the two machines (scipy's Spearman)."""
    from scipy import stats
    from statsmodels.stats.multitest import multipletests

    from igx_lite.experiments.statistics import compare_seeds, welch_interval

    if set(first["measures"]) != set(second["measures"]):
        raise ValueError(f"the two records have different arms: {sorted(first['measures'])} and {sorted(second['measures'])}")
    names = [r["provenance"]["machine"]["cpu"] for r in (first, second)]
    if names[0] == names[1]:
        names = [f"{n} ({r['provenance']['date'][:10]})" for n, r in zip(names, (first, second))]
    primaries = [r["analysis"]["primary"] for r in (first, second)]
    same = primaries[0]["verdict"].split(" (")[0] == primaries[1]["verdict"].split(" (")[0]
    lines = [f"1. Primary, {primaries[0]['a']} against {primaries[0]['b']}: "
             + "; ".join(f"on the {n}, {p['difference']:+.2f} (Welch p = {p['p']:.4f}): {p['verdict']}"
                         for n, p in zip(names, primaries))
             + (". The same verdict." if same else ". Different verdicts.")]
    for n, r in zip(names, (first, second)):
        found = [f"{c['a']} vs {c['b']} on {c['measure']} ({c['difference']:+.2f})" for c in r["analysis"]["secondary"]
                 if np.isfinite(c["p_holm"]) and c["p_holm"] < alpha]
        lines.append(f"{len(lines) + 1}. Secondary comparisons significant after Holm's correction on the {n}: "
                     f"{'; '.join(found) if found else 'none'} (of {len(r['analysis']['secondary'])}).")
    by_seed = [{label: {m["seed"]: m["test_contacts"] for m in runs} for label, runs in r["measures"].items()}
               for r in (first, second)]  # each machine's catches per arm, seed by seed
    catches = [{label: list(seeds.values()) for label, seeds in machine.items()} for machine in by_seed]
    arms = list(first["measures"])
    compared = [compare_seeds(catches[1][label], catches[0][label], alpha) for label in arms]
    holm = multipletests([c["p"] for c in compared], alpha=alpha, method="holm")[1]
    lines.append(f"4. Each arm's catches per test episode: the {names[0]}'s mean, the {names[1]}'s, and the second minus "
                 f"the first (95% interval, Welch; Holm across the {len(arms)} arms; smallest difference detectable with "
                 "80% power):")
    for label, c, p_holm in zip(arms, compared, holm):
        low, high = welch_interval(catches[1][label], catches[0][label])
        lines.append(f"   {label}: {c['mean_b']:.2f} and {c['mean_a']:.2f}, {c['difference']:+.2f} [{low:+.2f}, {high:+.2f}], "
                     f"Holm p = {p_holm:.2f}, detectable {c['detectable']:.2f}")
    differ = [label for label, p_holm in zip(arms, holm) if p_holm < alpha]
    lines.append("5. " + (f"The machines differ detectably for {', '.join(differ)}." if differ else
                          "No arm differs detectably between the machines."))
    paired = []
    for label in arms:
        a, b = by_seed[0][label], by_seed[1][label]
        seeds = sorted(set(a) & set(b))
        rho = stats.spearmanr([a[k] for k in seeds], [b[k] for k in seeds])
        paired.append(f"{label} {rho.statistic:+.2f} (p = {rho.pvalue:.2f}, {len(seeds)} seeds)")
    lines.append("6. Seed by seed, a seed's catches on one machine against the other's (Spearman rho): "
                 + "; ".join(paired) + ".")
    a, b = primaries[0]["a"], primaries[0]["b"]
    intervals = [welch_interval(c[a], c[b]) for c in catches]
    lines.append(f"7. The primary comparison on both sweeps together: {a} minus {b}, 95% interval (Welch) "
                 + " and ".join(f"[{lo:+.2f}, {hi:+.2f}] on the {n}" for (lo, hi), n in zip(intervals, names))
                 + ". The sweeps share their seeds (the same initial weights and episode seeds on both machines), so "
                 "they are not twice as many independent seeds and are not pooled; each allows what its interval "
                 f"allows, and between them a gain of up to {max(hi for _, hi in intervals):.1f} or a loss of up to "
                 f"{max(-lo for lo, _ in intervals):.1f} catches per episode is not ruled out.")
    best, ranked = [], []
    for n, c in zip(names, catches):
        first_arm, second_arm = sorted(c, key=lambda label: -np.mean(c[label]))[:2]
        top = compare_seeds(c[first_arm], c[second_arm], alpha)
        best.append(first_arm)
        ranked.append(f"on the {n}, {first_arm} ({top['mean_a']:.2f}), then {second_arm} ({top['mean_b']:.2f}), "
                      f"{top['difference']:.2f} apart (Welch p = {top['p']:.3f}, detectable {top['detectable']:.2f})")
    lines.append("8. The arm that caught most: " + "; ".join(ranked) + ". "
                 + ("The same arm on both machines" if best[0] == best[1] else "A different arm on each machine")
                 + "; each pair was picked after looking at the means, so its p is a description, not a test.")
    return "\n".join(lines)


def readme_block(data: str | Path) -> str:
    """The README's experiment-4 block (between README_START and README_END): the five lines and where
    they come from once the experiment is complete, else the count of finished runs."""
    done, record, complete = exp4_status(data)
    if not complete:
        return (f"**Status.** {sum(done.values())} runs of experiment 4 finished ("
                + ", ".join(f"{k} {v}" for k, v in done.items())
                + "); no outcome is shown before all are in. `python -m igx_lite reproduce exp4` continues the sweep.")
    prov = record["provenance"]
    seconds = [m["train_seconds"] for runs in record["measures"].values() for m in runs]
    return (f"Computed by `igx_lite.experiments.exp4_report.exp4_conclusion` from `data/exp4/results.json` (`{prov['command']}`, "
            f"{commits_text(prov['commit'])}, {prov['machine']['cpu']}, {prov['machine']['cores']} cores, {prov['date']}; "
            f"{len(seconds)} runs, {sum(seconds) / 3600:.1f} hours of training on one core each, "
            f"{min(seconds):.0f}-{max(seconds):.0f} s per run):\n\n```text\n{exp4_conclusion(record)}\n```\n\n"
            "What its arms can and cannot show (written after the results, not part of the design; computed by "
            "`igx_lite.experiments.exp4_report.exp4_reading` from the committed runs):\n\n"
            f"```text\n{exp4_reading(record, data)}\n```\n\n"
            "The full tables: `data/exp4/results.md`; every seed and the curves: notebook 07."
            + reproduction_block(record, data))


REPRODUCTION = "exp4_amd"
"""The folder of ``data/`` that holds experiment 4 retrained from an empty folder on a second kind of CPU, an AMD
EPYC (every run's summary and metrics; its results.json and results.md, written by the sweep; timing.txt)."""


def reproduction_block(record: dict, data: str | Path) -> str:
    """The README's lines on experiment 4 retrained on another machine (:func:`reproduction_reading`), or
    nothing while ``data/REPRODUCTION`` holds no complete sweep."""
    folder = Path(data) / REPRODUCTION
    if not (folder / "results.json").exists():
        return ""
    second = read_json(folder / "results.json", dict, f"delete {folder} and train it again")
    prov = second["provenance"]
    return (f"\n\nThe same {sum(len(runs) for runs in second['measures'].values())} runs retrained from an empty folder "
            f"on another kind of CPU, {prov['machine']['cpu']} ({prov['machine']['cores']} cores, {commits_text(prov['commit'])}, "
            f"{prov['date'][:10]}; `data/{REPRODUCTION}`, its command and time in `data/{REPRODUCTION}/timing.txt`), read "
            "as a replication by `igx_lite.experiments.exp4_report.reproduction_reading`:\n\n"
            f"```text\n{reproduction_reading(record, second)}\n```")


WIDTH = 116
"""The longest line of a computed block as the docs hold it."""


def folded(text: str, width: int = WIDTH) -> str:
    """Markdown as the docs hold it: every paragraph of prose, and every line of a fenced block, folded at
    ``width`` (a fenced line's continuation indented three more spaces than the line)."""
    import textwrap

    out, fence = [], False
    for paragraph in text.split("\n"):
        if paragraph.startswith("```"):
            fence = not fence
            out.append(paragraph)
            continue
        indent = " " * (len(paragraph) - len(paragraph.lstrip()))
        out.extend(textwrap.wrap(paragraph, width, subsequent_indent=indent + "   " * fence, break_on_hyphens=False,
                                 break_long_words=False, drop_whitespace=True) or [""])
    return "\n".join(out)


def write_readme_block(readme: str | Path, data: str | Path, start: str = README_START, end: str = README_END,
                       block=readme_block) -> str:
    """Rewrite the block between ``start`` and ``end`` of a markdown page (``docs/results.md``) with ``block(data)``
    (experiment 4's by default), folded at WIDTH (:func:`folded`; ``make readme``); returns what it wrote."""
    readme = Path(readme)
    text = readme.read_text()
    if start not in text or end not in text:
        raise ValueError(f"{readme} has no such block ({start} ... {end})")
    head, rest = text.split(start, 1)
    written = folded(block(data))
    readme.write_text(f"{head}{start}\n{written}\n{end}{rest.split(end, 1)[1]}")
    return written
