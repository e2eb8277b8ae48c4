"""Experiment 5: what do Go-Explore's phases do? (notebook 08)

Experiment 4 found that its Go-Explore arm (the live phases, no curiosity) caught more than plain MADDPG.
Its arms could not say why: a phase adds 50 transitions after every episode (the buffer never evicts, so
those arms learn from about a third more data), it starts from a cell returned to from the archive, and a
quarter of its phases are driven by the frozen prey, which then acts at random. Experiment 5 separates
these, on fresh run seeds (``FIRST_SEED``..), with everything else as in experiment 4 (the game, the
frozen prey, the 2,000-episode budget, the evaluation and the endpoint: catches per test episode on the
100 held-out test episodes):

    MADDPG                         (a) plain MADDPG
    Go-Explore (live)              (b) experiment 4's arm: phases from archive cells
    Matched continuation           (c) the same phases, started where the episode ended (no archive)
    Go-Explore (live), no prey     (d) as (b), but the prey never drives a phase (it always plays its policy)
    Go-Explore (paper)             (e) the phases of I-Go-Explore (paper), no curiosity

The design (the one primary comparison, (b) against (c), the secondary ones and the seeds per arm) is in
notebook 08, committed before any run of this experiment existed; this module only runs and tabulates,
with experiment 4's measures and analysis (:func:`igx_lite.experiments.exp4.analyse_arms`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from igx_lite.experiments.exp4 import Arm, arm_config, run_arms
from igx_lite.experiments.exp4_report import arms_status
from igx_lite.lab.provenance import commits_text
from igx_lite.lab.sweep import RunSpec

FIRST_SEED = 100
"""Run seeds FIRST_SEED.. FIRST_SEED + SEEDS - 1: never used by experiments 1-4 (0-29) nor their pilots (900-902)."""
SEEDS = 50
"""Seeds per arm, chosen before any run (notebook 08: 6.14 catches per episode detectable at 80% power)."""


ARMS = (
    Arm("MADDPG", "maddpg", "maddpg", False),
    Arm("Go-Explore (live)", "ge_live", "ge", True),
    Arm("Matched continuation", "continuation", "ge", True, (("start", "episode_end"),)),
    Arm("Go-Explore (live), no prey", "ge_live_no_prey", "ge", True, (("driver", "predators"),)),
    Arm("Go-Explore (paper)", "ge_paper", "ge", False),
)
PRIMARY = ("Go-Explore (live)", "Matched continuation")
"""The one primary comparison, named in advance: does returning to archive cells matter beyond the extra
transitions? Welch's two-sided t-test on the endpoint, alpha 0.05."""
SECONDARY = (
    ("Matched continuation", "MADDPG", "test_contacts"),
    ("Go-Explore (live)", "MADDPG", "test_contacts"),
    ("Go-Explore (live)", "Go-Explore (live), no prey", "test_contacts"),
    ("Go-Explore (paper)", "MADDPG", "test_contacts"),
)
"""The secondary comparisons (Welch, Holm-corrected together): the extra data; experiment 4's +7.5 on
fresh seeds; the random prey in the phases; the paper's phases."""


def exp5_specs(out: Path, seeds: int = SEEDS, smoke: bool = False) -> list[RunSpec]:
    """Every run, seed by seed (a sweep stopped early still compares every arm)."""
    from igx_lite.experiments.sweeps import smoke_config

    command = f"python -m igx_lite reproduce exp5 --seeds {seeds}" + (" --smoke" if smoke else "")
    specs = []
    for seed in range(FIRST_SEED, FIRST_SEED + seeds):
        for arm in ARMS:
            config = arm_config(arm, seed)
            config = smoke_config(config) if smoke else config
            specs.append(RunSpec(config, out / "exp5" / arm.folder / f"seed_{seed}", command))
    return specs


def finished(out: str | Path) -> dict[str, int]:
    """How many runs of each arm have finished (what notebook 08 shows until the sweep is complete)."""
    return status(out)[0]


def reproduce_exp5(out: str | Path = "data", seeds: int = SEEDS, workers: int = 2, smoke: bool = False,
                   progress: bool = True, executor=None, batch_seeds: int | None = 1) -> dict:
    """Run every run of experiment 5 that ``out/exp5`` lacks (on ``executor``, else a local process pool of
    ``workers``), then write its results (results.json/.md)."""
    out = Path(out)
    specs = exp5_specs(out, seeds, smoke)
    return run_arms("exp5", specs, ARMS, PRIMARY, SECONDARY, out / "exp5", seeds, smoke, workers, executor, progress,
                    batch_seeds=batch_seeds, shown=relabel, first_seed=FIRST_SEED)


LABELS = {"Matched continuation": "End-state continuation"}
"""Labels renamed after the results: the continuation was matched to Go-Explore (live) in its rule (length limit,
actions, arena rule, driver), not in its data. The design cells of notebook 08 and ``results.json`` keep the
pre-registered label; readings, tables and figures show this one (:func:`relabel`)."""


def relabel(record: dict) -> dict:
    """A copy of experiment 5's ``results.json`` record with LABELS applied to its arms, measures and comparisons."""
    def name(label):
        return LABELS.get(label, label)

    a = record["analysis"]
    return {**record, "arms": {name(k): v for k, v in record["arms"].items()},
            "measures": {name(k): v for k, v in record["measures"].items()},
            "analysis": {**a, "arms": {name(k): v for k, v in a["arms"].items()},
                         "primary": {**a["primary"], "a": name(a["primary"]["a"]), "b": name(a["primary"]["b"])},
                         "secondary": [{**c, "a": name(c["a"]), "b": name(c["b"])} for c in a["secondary"]]}}


DESIGN_COMMIT = "3a0fc34"
"""The commit that holds notebook 08's design cells, made before any run of experiment 5 existed."""
README_START = "<!-- exp5 state: written by igx_lite.experiments.exp5.readme_block from data/exp5 -->"
README_END = "<!-- /exp5 state -->"
VERDICTS = {"HELPS": "returning to the archive helps", "HURTS": "returning to the archive hurts"}


def status(data: str | Path) -> tuple[dict, dict | None, bool]:
    """Experiment 5's :func:`igx_lite.experiments.exp4_report.arms_status`."""
    return arms_status(data, "exp5", ARMS, range(FIRST_SEED, FIRST_SEED + SEEDS))


def verdict(record: dict, data: str | Path | None = None) -> str:
    """The one plain verdict on the primary question, with the smallest difference these seeds detect; given
    ``data`` (the runs' folder), with the confound the runs show in the same sentence: the two arms' phases added
    different numbers of transitions, so the test does not isolate where a phase starts."""
    p = record["analysis"]["primary"]
    word = next((v for k, v in VERDICTS.items() if p["verdict"] == k), "no detectable effect at this power")
    text = (f"{word}, by the design's test: {p['a']} minus {p['b']} {p['difference']:+.2f} catches per test episode "
            f"(Welch p = {p['p']:.4f}; the smallest difference these seeds detect with 80% power: {p['detectable']:.2f})")
    if data is None:
        return text
    steps = {label: np.mean([s["explore_steps"] for s in phase_summaries(record, data, label)]) for label in (p["a"], p["b"])}
    return (f"{text}; but the two arms' phases also added different data ({steps[p['a']]:,.0f} against "
            f"{steps[p['b']]:,.0f} transitions per run), so the test does not isolate where a phase starts")


def phase_summaries(record: dict, data: str | Path, label: str) -> list[dict]:
    """The summaries of one arm's runs (by its label, renamed or as registered)."""
    from igx_lite.lab.files import read_json

    folder = {LABELS.get(arm.label, arm.label): arm.folder for arm in ARMS} | {arm.label: arm.folder for arm in ARMS}
    return [read_json(Path(data) / "exp5" / folder[label] / f"seed_{m['seed']}" / "summary.json")
            for m in record["measures"][label]]


def readme_block(data: str | Path) -> str:
    """The README's experiment-5 block: the count of finished runs until the sweep is complete, then the verdict."""
    from igx_lite.experiments.exp4_report import exp4_conclusion

    done, record, complete = status(data)
    header = (f"Experiment 5 (notebook 08; design committed in {DESIGN_COMMIT} before any of its runs): does returning "
              f"to archive cells matter beyond the extra transitions? {PRIMARY[0]} against "
              f"{LABELS.get(PRIMARY[1], PRIMARY[1])}, "
              f"{SEEDS} seeds per arm (run seeds {FIRST_SEED}-{FIRST_SEED + SEEDS - 1}).")
    if not complete:
        return (f"{header}\n\n**Status.** {sum(done.values())} of {SEEDS * len(ARMS)} runs finished ("
                + ", ".join(f"{k} {v}" for k, v in done.items())
                + "); no outcome is shown before all are in. `python -m igx_lite reproduce exp5` continues the sweep.")
    prov, record = record["provenance"], relabel(record)
    return (f"{header}\n\n**Verdict: {verdict(record, data)}.** The verdict word is the design's; line 3 of the "
            "reading below measures the confound. (The design's label for the continuation is \"Matched continuation\": "
            "it was matched in its rule, not in its data.) Computed by `igx_lite.experiments.exp5.verdict` from "
            f"`data/exp5/results.json` (`{prov['command']}`, {commits_text(prov['commit'])}, {prov['machine']['cpu']}):"
            f"\n\n```text\n{exp4_conclusion(record)}\n```\n\n"
            "What its arms can and cannot show (written after the results, not part of the design; computed by "
            "`igx_lite.experiments.exp5.exp5_reading` from the committed runs; notebook 08 says what it does not show):"
            f"\n\n```text\n{exp5_reading(record, data)}\n```")


def exp5_reading(record: dict, data: str | Path) -> str:
    """What experiment 5's arms can and cannot show, computed from ``results.json`` and the runs' summaries
    (written after the results, not part of the design): experiment 4's reading of each arm
    (:func:`igx_lite.experiments.exp4_report.exp4_reading`), then whether the continuation was matched in the
    transitions its phases added, what its phase data did against none, and whether a seed's phase length
    follows its catches. Labels as shown (LABELS)."""
    from dataclasses import replace

    from scipy import stats

    from igx_lite.experiments.exp4_report import exp4_reading

    record = relabel(record)  # the labels shown (LABELS); the record may come renamed or as registered
    measures, a = record["measures"], record["analysis"]
    shown = tuple(replace(arm, label=LABELS.get(arm.label, arm.label)) for arm in ARMS)

    def summaries(label: str) -> list[dict]:
        return phase_summaries(record, data, label)

    b, c = (LABELS.get(label, label) for label in PRIMARY)
    steps_b, steps_c = ([s["explore_steps"] for s in summaries(label)] for label in (b, c))
    buffer_b = np.mean([s["env_steps"] + s["explore_steps"] for s in summaries(b)])
    extra = next(s for s in a["secondary"] if (s["a"], s["b"]) == (c, "MADDPG"))
    catches_c = [m["test_contacts"] for m in measures[c]]
    rho, rho_p = stats.spearmanr(steps_c, catches_c)
    lines = [
        exp4_reading(record, data, shown, "exp5"),
        f"3. Matched in its rule, not in its data: a phase of either arm ends when its driver leaves the arena, and "
        f"one that starts where the episode ended starts wherever the agents then are (line 2: its predators are "
        f"inside the arena in fewer of its phase steps). {c}'s phases added {np.mean(steps_c):,.0f} "
        f"transitions per run ({min(steps_c):,}-{max(steps_c):,}), {b}'s {np.mean(steps_b):,.0f} "
        f"({min(steps_b):,}-{max(steps_b):,}): the primary comparison differs in where the phases start and in "
        f"{np.mean(steps_b) - np.mean(steps_c):,.0f} transitions ({(np.mean(steps_b) - np.mean(steps_c)) / buffer_b:.0%} "
        f"of {b}'s buffer).",
        f"4. Phase data from the episode's end, {c} against MADDPG: its phases added {np.mean(steps_c):,.0f} transitions "
        f"per run, {np.mean(steps_c) / np.mean(steps_b):.0%} of {b}'s, from other starts and with other content (line 2): "
        f"{extra['difference']:+.2f} catches per episode (Holm p = {extra['p_holm']:.2f}), smallest difference detectable "
        f"{extra['detectable']:.2f}. This is not the extra data alone: it does not show that {b}'s transitions, "
        f"without its starts, would do nothing.",
        f"5. Within {c}, a seed's phase steps against its test catches: Spearman rho = {rho:+.2f} (p = {rho_p:.1g}). "
        f"The phase length is partly an outcome (predators that stay in the arena keep their phases going), so this "
        f"is not a dose-response of the data.",
    ]
    return "\n".join(lines)
