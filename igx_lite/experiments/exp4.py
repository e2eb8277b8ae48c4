"""Experiment 4: does exploration help the predators find their sparse reward? (notebook 07)

The paper's question, asked so that an experiment can answer it. Only the predators learn;
the prey is frozen (the greedy policy of the prey that plain MADDPG trained in experiment 1, seed
0: ``PREY_MODEL``), so every difference in catches is the predators' own. Five arms, each ``SEEDS`` seeds of ``EPISODES`` episodes of 100 steps in the
default regime, the paper's game (view radius 0.5, its rewards):

    MADDPG                   plain MADDPG
    ICM (live)               + a curiosity module per agent, the live scale (LIVE_ICM)
    Go-Explore (live)        + the live exploration phases (LIVE_GOEXPLORE), no curiosity
    I-Go-Explore (live)      both: the method, with settings that reach the game
    I-Go-Explore (paper)     both, with the paper's protocol settings

Endpoint: catches (predator-prey contacts) per test episode against the frozen prey, on the 100
held-out test episodes. The design, the one primary comparison and the tests are in notebook 07,
written before any run of this experiment existed; this module only runs and tabulates.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from igx_lite.env import GameConfig
from igx_lite.experiments.paper import regime_configs
from igx_lite.experiments.statistics import bootstrap_ci, compare_seeds, iqm, probability_of_improvement
from igx_lite.goexplore import GoExploreConfig
from igx_lite.icm import ICMConfig
from igx_lite.lab.files import drawn_from, folder_lock, note_drawn, read_json, write_if_changed, write_record
from igx_lite.lab.provenance import runs_provenance
from igx_lite.lab.run_folder import SUMMARY, read_summary
from igx_lite.lab.sweep import RunSpec, run_all
from igx_lite.train_config import CURIOUS, EXPLORING, TrainConfig

EPISODES = 2000
"""Training episodes per run: a budget in which plain MADDPG's predators learn to catch the frozen prey
(pilot seeds 900 and 901, notebook 07)."""
PREY_MODEL = "data/default/long_maddpg/seed_0/model.pt"
"""The frozen prey: experiment 1's plain MADDPG prey, seed 0 (it keeps inside the arena)."""
SEEDS = 30
"""Seeds per arm (run seeds 0..29)."""
EVAL_EVERY = 20
"""Training episodes between evaluations (5 greedy episodes on the fixed evaluation seeds)."""
TEST_EPISODES = 100
EXPLORE_STEPS = 50
"""Exploration steps after every episode, the paper's experiment 1."""
RELIABLE = 1.0
"""A catch is *reliable* from the first evaluation after which the mean of the next RELIABLE_WINDOW
evaluations is at least RELIABLE contacts per episode."""
RELIABLE_WINDOW = 5


@dataclass(frozen=True)
class Arm:
    label: str
    folder: str
    method: str
    live: bool
    """The live preset's curiosity and phases (LIVE_ICM, LIVE_GOEXPLORE), or the paper's."""
    phases: tuple = ()
    """Changes to the arm's GoExploreConfig, as (field, value) pairs (experiment 5's arms)."""


ARMS = (
    Arm("MADDPG", "maddpg", "maddpg", False),
    Arm("ICM (live)", "icm_live", "icm", True),
    Arm("Go-Explore (live)", "ge_live", "ge", True),
    Arm("I-Go-Explore (live)", "igx_live", "igx", True),
    Arm("I-Go-Explore (paper)", "igx_paper", "igx", False),
)
PRIMARY = ("I-Go-Explore (live)", "MADDPG")
"""The one primary comparison, named in advance: Welch's two-sided t-test on the endpoint, alpha 0.05."""
SECONDARY = (
    ("ICM (live)", "MADDPG", "test_contacts"),
    ("Go-Explore (live)", "MADDPG", "test_contacts"),
    ("I-Go-Explore (paper)", "MADDPG", "test_contacts"),
    ("I-Go-Explore (live)", "I-Go-Explore (paper)", "test_contacts"),
    ("I-Go-Explore (live)", "MADDPG", "auc"),
    ("I-Go-Explore (live)", "MADDPG", "first_reliable_catch"),
)
"""The secondary comparisons (Welch, Holm-corrected together): (arm a, arm b, measure)."""
SECONDS_PER_RUN = {"maddpg": 155, "icm": 210, "ge": 180, "igx": 235}
"""Seconds per run of EPISODES episodes, one run per process, for the up-front estimate: the medians of the
committed runs' train_seconds, rounded to 5 s (data/exp4; Intel Xeon, two runs at a time on 2 cores, often
beside other work; tests/test_exp4.py checks them against the data)."""
BATCHED_SECONDS_PER_RUN = {"maddpg": 60, "icm": 95, "ge": 70, "igx": 105}
"""The same in seed batches of 10: the medians of data/exp4_amd's train_seconds (a tenth of its batch's time
each; AMD EPYC, two batches at a time on 2 cores, nothing else running), rounded to 5 s."""


def arm_config(arm: Arm, seed: int, episodes: int = EPISODES) -> TrainConfig:
    """The training run of ``arm`` with run seed ``seed``."""
    maddpg, icm, goexplore = regime_configs("live" if arm.live else "default")
    return TrainConfig(
        method=arm.method, episodes=episodes, seed=seed, game=GameConfig(max_steps=100), maddpg=maddpg,
        icm=icm if arm.method in CURIOUS else ICMConfig(),
        goexplore=(replace(goexplore, **{"explore_steps": EXPLORE_STEPS, **dict(arm.phases)}) if arm.method in EXPLORING
                   else GoExploreConfig()),
        prey="frozen", prey_model=PREY_MODEL, eval_every=EVAL_EVERY, checkpoint_every=5 * EVAL_EVERY, test_episodes=TEST_EPISODES)


def exp4_specs(out: Path, seeds: int = SEEDS, smoke: bool = False) -> list[RunSpec]:
    """Every run, seed by seed (a sweep stopped early still compares every arm)."""
    from igx_lite.experiments.sweeps import smoke_config

    command = f"python -m igx_lite reproduce exp4 --seeds {seeds}" + (" --smoke" if smoke else "")
    specs = []
    for seed in range(seeds):
        for arm in ARMS:
            config = arm_config(arm, seed)
            config = smoke_config(config) if smoke else config
            specs.append(RunSpec(config, out / "exp4" / arm.folder / f"seed_{seed}", command))
    return specs


def estimate_seconds(specs: list[RunSpec], workers: int, batched: bool = False) -> float:
    """Wall seconds the unfinished runs should take on ``workers`` cores, one run per process
    (SECONDS_PER_RUN) or in seed batches (BATCHED_SECONDS_PER_RUN)."""
    per_run = BATCHED_SECONDS_PER_RUN if batched else SECONDS_PER_RUN
    todo = [s for s in specs if not (s.out / SUMMARY).exists()]
    scale = [s.config.episodes / EPISODES for s in todo]
    return sum(per_run[s.config.method] * k for s, k in zip(todo, scale)) / max(workers, 1)


def first_reliable_catch(episodes: np.ndarray, contacts: np.ndarray, budget: int) -> float:
    """The training episode of the first evaluation from which the next RELIABLE_WINDOW evaluations
    average at least RELIABLE contacts; ``budget`` (the run's length) when there is none."""
    for k in range(len(contacts) - RELIABLE_WINDOW + 1):
        if contacts[k : k + RELIABLE_WINDOW].mean() >= RELIABLE:
            return float(episodes[k])
    return float(budget)


def run_measures(folder: Path) -> dict:
    """One finished run: the endpoint and the secondary measures, from its summary and metrics."""
    from igx_lite.lab.run_folder import read_metrics

    summary = json.loads((folder / SUMMARY).read_text())
    rows = read_metrics(folder)
    episodes = np.array([r["episode"] for r in rows])
    contacts = np.array([r["eval_contacts"] for r in rows])
    return {
        "seed": summary["seed"],
        "test_contacts": summary["test"]["contacts_per_episode"],
        "auc": float(contacts.mean()),  # the area under the evaluation curve, per episode of training
        "first_reliable_catch": first_reliable_catch(episodes, contacts, summary["episodes"]),
        "train_seconds": summary["train_seconds"],
        "curve": contacts.tolist(),
        "curve_episodes": episodes.tolist(),
    }


def reproduce_exp4(out: str | Path = "data", seeds: int = SEEDS, workers: int = 2, smoke: bool = False,
                   progress: bool = True, executor=None, batch_seeds: int | None = 1) -> dict:
    """Run every run of experiment 4 that ``out/exp4`` lacks (on ``executor``, else a local process pool of
    ``workers``), then write its results (results.json/.md)."""

    out = Path(out)
    specs = exp4_specs(out, seeds, smoke)
    record = run_arms("exp4", specs, ARMS, PRIMARY, SECONDARY, out / "exp4", seeds, smoke, workers, executor, progress,
                      batch_seeds=batch_seeds)
    write_exp4_recordings(out / "exp4")
    return record


RECORDED_ARMS = ("maddpg", "ge_live")
"""The arms whose predators the recording shows: plain MADDPG and Go-Explore (live), the phases alone against
no phases (a secondary comparison here, which experiment 5 replicates on fresh seeds)."""
LABELS = {arm.folder: arm.label for arm in ARMS}
RECORDED_SEED, RECORDED_EPISODES = 0, 10
"""Seed 0 of each arm (a run that keeps its model.pt), on the first 10 test seeds, the same for both."""
RECORDING = "recordings/maddpg_vs_ge_live.rrd"
"""Where in experiment 4's folder the recording lies."""


def write_exp4_recordings(folder: Path) -> list[Path]:
    """Test episodes of the RECORDED_ARMS arms' trained predators (seed RECORDED_SEED of each) against the
    frozen prey, side by side in one recording (``folder/RECORDING``): episode k of both arms from the same test
    seed, on the same frames (:func:`igx_lite.viz.comparison.write_comparison`). Nothing is written when an arm's
    seed keeps no model.pt; a recording already drawn from these two models is kept (rerun stamps each file it
    writes, so writing it again would change the committed bytes, not what they show;
    :func:`igx_lite.lab.files.drawn_from`): delete it to write it again. Returns the files written: that one,
    or none."""
    from igx_lite.lab.run_folder import MODEL, load_model
    from igx_lite.rollout import play_episode
    from igx_lite.train_config import TEST_SEED
    from igx_lite.viz.comparison import write_comparison

    path, runs = folder / RECORDING, [folder / arm / f"seed_{RECORDED_SEED}" for arm in RECORDED_ARMS]
    if not all((run / MODEL).exists() for run in runs) or drawn_from(path, [run / MODEL for run in runs]):
        return []
    test_seeds, arms, scenes = range(TEST_SEED, TEST_SEED + RECORDED_EPISODES), {}, []
    for arm, run in zip(RECORDED_ARMS, runs):
        trainer = load_model(run)
        arms[LABELS[arm]] = [play_episode(trainer.eval_game, trainer.learner.act, s) for s in test_seeds]
        scenes.append(trainer.eval_game.scene())
    written = write_comparison(path, scenes[0], arms, recording_id=f"exp4/{Path(RECORDING).stem}")
    note_drawn(path, [run / MODEL for run in runs])
    return [written]


def run_arms(name: str, specs: list[RunSpec], arms, primary, secondary, folder: Path, seeds: int, smoke: bool,
             workers: int, executor=None, progress: bool = True, batch_seeds: int | None = 1, shown=None,
             **extra) -> dict:
    """Train the runs of an experiment of arms (4 and 5) that ``folder`` lacks, holding its lock, on ``executor``
    (else a local process pool of ``workers``), after saying how long that should take; then write its measures,
    analysis (:func:`analyse_arms`) and provenance: ``results.md``, then ``results.json`` last. ``extra``: more
    entries of the record (experiment 5's ``first_seed``, also named in the up-front line). ``shown``: how the record
    is shown in ``results.md`` (experiment 5's arms renamed after the results, :func:`igx_lite.experiments.exp5.relabel`;
    ``results.json`` keeps the registered labels)."""
    workers = getattr(executor, "cpus", workers)  # a cluster runs as many at once as it has CPUs
    batched = batch_seeds != 1
    todo, left = sum(not (s.out / SUMMARY).exists() for s in specs), estimate_seconds(specs, workers, batched)
    seeds_named = f", run seeds {extra['first_seed']}-{extra['first_seed'] + seeds - 1}" if "first_seed" in extra else ""
    duration = f"{left / 60:.0f} minutes" if left < 7200 else f"{left / 3600:.1f} hours"
    print(f"experiment {name[3:]}: {len(specs)} runs ({len(arms)} arms x {seeds} seeds{seeds_named}), {todo} to train: "
          f"about {duration} on {workers} worker{'s' * (workers != 1)}"
          + (" in seed batches (from times measured on an AMD EPYC)" if batched and todo else "")
          + ("" if not todo else "; stop at will, it resumes run by run"))
    start = time.perf_counter()
    with folder_lock(folder, f"reproduce {name}"):  # one sweep writes this folder at a time
        run_all(specs, workers=workers, executor=executor, progress=progress, batch_seeds=batch_seeds)
        measures = {arm.label: [run_measures(s.out) for s in specs if s.out.parent.name == arm.folder] for arm in arms}
        record = {"experiment": name, "seeds": seeds, **extra, "smoke": smoke, "episodes": specs[0].config.episodes,
                  "arms": {arm.label: arm.folder for arm in arms}, "measures": measures,
                  "analysis": analyse_arms(measures, primary, secondary),
                  "sweep_seconds": round(time.perf_counter() - start, 1),
                  "provenance": runs_provenance([read_summary(s.out) for s in specs])}  # who trained the runs, where
        text = format_exp4(shown(record) if shown else record)
        # Rewritten only when a number changed: a rebuild on complete runs leaves both files as they are
        # (with the sweep_seconds of the sweep that trained them).
        write_if_changed(folder / "results.md", (text + "\n").encode())
        if not todo and (folder / "results.json").exists():  # nothing trained now: the time of the sweep that did
            old = read_json(folder / "results.json", dict, "delete it: it is written again")
            record["sweep_seconds"] = old.get("sweep_seconds", record["sweep_seconds"])
        write_record(folder / "results.json", record, volatile=("sweep_seconds",))  # last: the tables are whole
    print(text)
    return record


def format_exp4(record: dict) -> str:
    """The tables of experiment 4, as results.md holds them."""
    a = record["analysis"]
    lines = [f"{record.get('experiment', 'exp4')}: catches per test episode against the frozen prey ({record['seeds']} seeds per arm, "
             f"{record['episodes']} episodes per run){' (smoke)' if record['smoke'] else ''}",
             f"  {'arm':22s} {'seeds':>5s} {'mean':>7s} {'IQM [95% bootstrap CI]':>26s} {'AUC':>6s} "
             f"{'first reliable catch':>21s}"]
    for label, s in a["arms"].items():
        lines.append(f"  {label:22s} {s['n']:5d} {s['mean']:7.2f} {s['iqm']:8.2f} [{s['iqm_ci'][0]:6.2f}, {s['iqm_ci'][1]:6.2f}]"
                     f" {s['auc_mean']:6.2f} {s['first_catch_median']:21.0f}")
    p = a["primary"]
    lines += ["", f"primary: {p['a']} vs {p['b']}: difference {p['difference']:+.2f} catches per episode, "
              f"Welch p = {p['p']:.4f}; probability of improvement {p['poi']:.2f} [{p['poi_ci'][0]:.2f}, {p['poi_ci'][1]:.2f}]; "
              f"detectable with 80% power: {p['detectable']:.2f}; verdict: {p['verdict']}",
              "secondary (Holm-corrected):"]
    for s in a["secondary"]:
        lines.append(f"  {s['a']} vs {s['b']} on {s['measure']}: difference {s['difference']:+.2f}, "
                     f"p = {s['p']:.4f}, Holm p = {s['p_holm']:.4f}; detectable {s['detectable']:.2f}")
    return "\n".join(lines)


def analyse_arms(measures: dict, primary: tuple, secondary: tuple, alpha: float = 0.05) -> dict:
    """Experiment 4's analysis (and experiment 5's, which is reported the same way). Per arm: mean, IQM with its bootstrap interval, AUC and first reliable catch; the primary comparison
    (Welch, with the probability of improvement and the smallest detectable difference) and the
    secondary ones, Holm-corrected together (statsmodels.stats.multitest)."""
    from statsmodels.stats.multitest import multipletests

    def values(label, key):
        return [m[key] for m in measures[label]]

    arms = {}
    for label, runs in measures.items():
        if not runs:
            continue
        x = values(label, "test_contacts")
        arms[label] = {"n": len(x), "mean": float(np.mean(x)), "iqm": iqm(x), "iqm_ci": bootstrap_ci(iqm, x),
                       "auc_mean": float(np.mean(values(label, "auc"))),
                       "first_catch_median": float(np.median(values(label, "first_reliable_catch")))}

    def compare(a, b, key):
        va, vb = values(a, key), values(b, key)
        if len(va) < 2 or len(vb) < 2:
            nan = float("nan")
            return {"a": a, "b": b, "measure": key, "difference": nan, "p": nan, "detectable": nan, "n": [len(va), len(vb)]}
        c = compare_seeds(va, vb, alpha)
        return {"a": a, "b": b, "measure": key, "difference": c["difference"], "p": c["p"],
                "detectable": c["detectable"], "n": [len(va), len(vb)]}

    p = compare(*primary, "test_contacts")
    x, y = values(primary[0], "test_contacts"), values(primary[1], "test_contacts")
    p["poi"] = probability_of_improvement(x, y) if x and y else float("nan")
    p["poi_ci"] = bootstrap_ci(probability_of_improvement, x, y) if len(x) > 1 and len(y) > 1 else (p["poi"], p["poi"])
    p["verdict"] = ("no data" if not np.isfinite(p["p"]) else
                    ("HELPS" if p["difference"] > 0 else "HURTS") if p["p"] < alpha else
                    f"NO DETECTABLE EFFECT (detectable at this power: {p['detectable']:.2f} catches per episode)")
    rest = [compare(a, b, key) for a, b, key in secondary]
    ps = [r["p"] for r in rest]
    finite = [k for k, v in enumerate(ps) if np.isfinite(v)]
    holm = multipletests([ps[k] for k in finite], alpha=alpha, method="holm")[1] if finite else []
    for r in rest:
        r["p_holm"] = float("nan")
    for k, v in zip(finite, holm):
        rest[k]["p_holm"] = float(v)
    return {"arms": arms, "primary": p, "secondary": rest}
