"""Experiment 6: at equal phase data, does where a phase starts change what the predators learn? (notebook 09)

Experiment 5 found Go-Explore (live) ahead of a continuation that started its phases where the episode ended,
but the two differed in their data as well as in their starts: the continuation's phases ended sooner (18.6
steps per episode against 32.3) and met less of the arena. Here every phase arm adds exactly the same
transitions per episode, ``PHASE_STEPS`` (experiment 5's Go-Explore (live) mean, 32.3, rounded down), by
construction (``GoExploreConfig(fill=True)``): a phase that ends early, because its driver left the arena, is
followed by another from a fresh start of the same kind, with the next driver, until the steps are spent.
Everything else is experiment 4's setting (the game, the frozen prey, the 2,000-episode budget, the evaluation
and the endpoint: catches per test episode on the 100 held-out test episodes), on fresh run seeds:

    MADDPG            (a) plain MADDPG: no phases
    Archive start     (b) phases from cells of the driver's archive (Go-Explore (live))
    End-state start   (c) phases from the state the episode ended in
    Earlier start     (d) phases from a state of the same episode drawn uniformly from its frames before the end

The design (the primary comparison, (b) against (c), the secondary ones and the seeds per arm) is in notebook
09, committed before any run of this experiment existed; this module runs and tabulates it with experiment 4's
measures and analysis (:func:`igx_lite.experiments.exp4.analyse_arms`).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from igx_lite.experiments.exp4 import Arm, arm_config, run_arms
from igx_lite.experiments.exp4_report import arms_status
from igx_lite.lab.provenance import commits_text
from igx_lite.lab.sweep import RunSpec

FIRST_SEED = 200
"""Run seeds FIRST_SEED.. FIRST_SEED + SEEDS - 1: never used by experiments 1-5 (0-29, 100-149) nor their
pilots (900-902)."""
SEEDS = 80
"""Seeds per arm, chosen before any run (notebook 09: at experiment 4's pooled sd, 10.85, the primary
comparison then detects 4.84 catches per episode with 80% power; 75 seeds are the fewest that detect 5)."""
PHASE_STEPS = 32
"""Exploration transitions after every episode, in every phase arm: experiment 5's Go-Explore (live) mean
(64,659 per 2,000 episodes, 32.3 per episode), rounded down."""
EQUAL_DATA = (("explore_steps", PHASE_STEPS), ("fill", True))

ARMS = (
    Arm("MADDPG", "maddpg", "maddpg", False),
    Arm("Archive start", "archive", "ge", True, EQUAL_DATA),
    Arm("End-state start", "end_state", "ge", True, (*EQUAL_DATA, ("start", "episode_end"))),
    Arm("Earlier start", "earlier", "ge", True, (*EQUAL_DATA, ("start", "earlier"))),
)
PRIMARY = ("Archive start", "End-state start")
"""The one primary comparison, named in advance: at equal data, does starting a phase at a cell of the archive,
rather than where the episode ended, change the catches? Welch's two-sided t-test on the endpoint, alpha 0.05."""
SECONDARY = (
    ("Earlier start", "End-state start", "test_contacts"),
    ("Archive start", "Earlier start", "test_contacts"),
    ("End-state start", "MADDPG", "test_contacts"),
    ("Archive start", "MADDPG", "test_contacts"),
)
"""The secondary comparisons (Welch, Holm-corrected together): any earlier start against the end; the archive's
choice against an earlier state of the same episode; the equal data alone (from the end state) against none;
the archive's phases at this length against none (experiments 4 and 5's Go-Explore gain, on fresh seeds)."""


def exp6_specs(out: Path, seeds: int = SEEDS, smoke: bool = False) -> list[RunSpec]:
    """Every run, seed by seed (a sweep stopped early still compares every arm)."""
    from igx_lite.experiments.sweeps import smoke_config

    command = f"python -m igx_lite reproduce exp6 --seeds {seeds}" + (" --smoke" if smoke else "")
    specs = []
    for seed in range(FIRST_SEED, FIRST_SEED + seeds):
        for arm in ARMS:
            config = arm_config(arm, seed)
            config = smoke_config(config) if smoke else config
            specs.append(RunSpec(config, out / "exp6" / arm.folder / f"seed_{seed}", command))
    return specs


def reproduce_exp6(out: str | Path = "data", seeds: int = SEEDS, workers: int = 2, smoke: bool = False,
                   progress: bool = True, executor=None, batch_seeds: int | None = 1) -> dict:
    """Run every run of experiment 6 that ``out/exp6`` lacks (on ``executor``, else a local process pool of
    ``workers``), then write its results (results.json/.md)."""
    out = Path(out)
    specs = exp6_specs(out, seeds, smoke)
    return run_arms("exp6", specs, ARMS, PRIMARY, SECONDARY, out / "exp6", seeds, smoke, workers, executor, progress,
                    batch_seeds=batch_seeds, first_seed=FIRST_SEED)


DESIGN_COMMIT = "e5196b3"
"""The commit that holds notebook 09's design cells, made before any run of experiment 6 existed."""
README_START = "<!-- exp6 state: written by igx_lite.experiments.exp6.readme_block from data/exp6 -->"
README_END = "<!-- /exp6 state -->"
VERDICTS = {"HELPS": "at equal data, starting at archive cells helps",
            "HURTS": "at equal data, starting at archive cells hurts"}


def status(data: str | Path) -> tuple[dict, dict | None, bool]:
    """Experiment 6's :func:`igx_lite.experiments.exp4_report.arms_status`."""
    return arms_status(data, "exp6", ARMS, range(FIRST_SEED, FIRST_SEED + SEEDS))


def finished(data: str | Path) -> dict[str, int]:
    """How many runs of each arm have finished (what notebook 09 shows until the sweep is complete)."""
    return status(data)[0]


def verdict(record: dict) -> str:
    """The one plain verdict on the primary question, with the smallest difference these seeds detect."""
    p = record["analysis"]["primary"]
    word = VERDICTS.get(p["verdict"], "at equal data, no detectable effect of the archive's start at this power")
    return (f"{word}: {p['a']} minus {p['b']} {p['difference']:+.2f} catches per test episode (Welch p = {p['p']:.4f}); "
            f"the smallest difference these seeds detect with 80% power: {p['detectable']:.2f}")


def phase_steps_by_evaluation(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """A run's training episodes at each evaluation and its exploration transitions so far (metrics.csv)."""
    with open(run / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return (np.array([int(r["episode"]) for r in rows]), np.array([int(r["explore_steps"]) for r in rows]))


def equal_data_check(record: dict, data: str | Path) -> dict:
    """Whether every phase arm's every run added exactly PHASE_STEPS transitions per episode, at every evaluation
    (metrics.csv) and at its end (summary.json): the runs checked and those that did not."""
    from igx_lite.lab.files import read_json

    folder, episodes = Path(data) / "exp6", record["episodes"]
    checked, off, budgets = 0, [], set()
    for arm in ARMS:
        if arm.method != "ge":
            continue
        for m in record["measures"][arm.label]:
            run = folder / arm.folder / f"seed_{m['seed']}"
            at, steps = phase_steps_by_evaluation(run)
            summary = read_json(run / "summary.json")
            k = summary["config"]["goexplore"]["explore_steps"]  # the run's own budget (a smoke run's is smaller)
            budgets.add(k)
            checked += 1
            if not (np.array_equal(steps, k * at) and summary["explore_steps"] == k * episodes):
                off.append(f"{arm.label} seed {m['seed']}")
    return {"runs": checked, "off": off, "per_episode": sorted(budgets)}


def exp6_reading(record: dict, data: str | Path) -> str:
    """What experiment 6's arms can and cannot show, computed from ``results.json``, the runs' summaries and
    metrics (written after the design, not part of it): the primary interval, the equal-data check, and what the
    phases of each arm contained (equal data need not be similar data)."""
    from igx_lite.experiments.statistics import welch_interval
    from igx_lite.experiments.exp4_report import interval_reading
    from igx_lite.lab.files import read_json

    measures, a = record["measures"], record["analysis"]
    p = a["primary"]
    catches = {label: [m["test_contacts"] for m in runs] for label, runs in measures.items()}
    low, high = welch_interval(catches[p["a"]], catches[p["b"]])
    check = equal_data_check(record, data)
    same = ("in every one" if not check["off"] else f"not in {len(check['off'])}: " + ", ".join(check["off"][:5]))
    lines = [f"1. Primary, {p['a']} minus {p['b']}: {p['difference']:+.2f} catches per test episode, 95% interval "
             f"(Welch) [{low:+.2f}, {high:+.2f}]: {interval_reading(low, high)}.",
             f"2. Equal data: {check['runs']} phase-arm runs checked at every evaluation; {'/'.join(map(str, check['per_episode']))} "
             f"phase transitions per training episode {same}.",
             "3. What each arm's phases contained (means over seeds; predators inside the arena, contacts per 1,000 "
             "phase steps, phases per episode):"]
    folder = Path(data) / "exp6"
    for arm in ARMS:
        if arm.method != "ge":
            continue
        summaries = [read_json(folder / arm.folder / f"seed_{m['seed']}" / "summary.json") for m in measures[arm.label]]
        phases = [s["exploration"]["explore"] for s in summaries]
        inside = np.mean([np.mean([v for k, v in e["inside"].items() if k.startswith("adversary")]) for e in phases])
        contacts = [e["contacts_per_1000"] for e in phases]
        per_episode = np.mean([s["explore_phases"] / s["episodes"] for s in summaries])
        lines.append(f"   {arm.label}: {np.mean([s['explore_steps'] for s in summaries]):,.0f} transitions per run; "
                     f"predators inside {inside:.0%} of phase steps; {np.mean(contacts):.1f} contacts per 1,000 "
                     f"({min(contacts):.1f}-{max(contacts):.1f}); {per_episode:.2f} phases per episode")
    lines.append("4. The secondary comparisons (differences in catches per test episode):")
    lines += [f"   {s['a']} minus {s['b']}: {s['difference']:+.2f} (Holm p = {s['p_holm']:.2f}; "
              f"detectable {s['detectable']:.2f})" for s in a["secondary"]]
    return "\n".join(lines)


def readme_block(data: str | Path) -> str:
    """The README's experiment-6 block: the count of finished runs until the sweep is complete, then the verdict."""
    from igx_lite.experiments.exp4_report import exp4_conclusion

    done, record, complete = status(data)
    header = (f"Experiment 6 (notebook 09; design committed in {DESIGN_COMMIT} before any of its runs): at equal "
              f"phase data ({PHASE_STEPS} transitions per episode in every phase arm), does where a phase starts "
              f"change what the predators learn? {PRIMARY[0]} against {PRIMARY[1]}, {SEEDS} seeds per arm "
              f"(run seeds {FIRST_SEED}-{FIRST_SEED + SEEDS - 1}).")
    if not complete:
        return (f"{header}\n\n**Status.** {sum(done.values())} of {SEEDS * len(ARMS)} runs finished ("
                + ", ".join(f"{k} {v}" for k, v in done.items())
                + "); no outcome is shown before all are in. `python -m igx_lite reproduce exp6` continues the sweep.")
    prov = record["provenance"]
    return (f"{header}\n\n**Verdict: {verdict(record)}.** Computed by `igx_lite.experiments.exp6.verdict` from "
            f"`data/exp6/results.json` (`{prov['command']}`, {commits_text(prov['commit'])}, {prov['machine']['cpu']}):"
            f"\n\n```text\n{exp4_conclusion(record)}\n```\n\n"
            "What its arms can and cannot show (computed by `igx_lite.experiments.exp6.exp6_reading` from the "
            f"committed runs; notebook 09 says what it does not show):\n\n```text\n{exp6_reading(record, data)}\n```")
