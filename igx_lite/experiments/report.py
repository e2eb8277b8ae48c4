"""One experiment's results as the notebooks 04-06 show them: read from ``data/``, never computed again.

:class:`Report` loads ``data/<regime>/results.json``, every run's ``summary.json`` and the random-play
baseline, and gives the tables, the per-seed figure and the verdicts. A notebook makes one and reads
from it; what differs between experiments is only what the notebook asks of it.

Its verdicts (is a column above another, above random play, near the paper?) are the methods it
inherits from :class:`igx_lite.experiments.verdicts.Verdicts`.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from igx_lite.experiments.paper import EXPERIMENTS, TEST_EPISODES, group_config
from igx_lite.experiments.statistics import ci95
from igx_lite.experiments.sweeps import load_results
from igx_lite.experiments.tables import group_results
from igx_lite.experiments.verdicts import Verdicts
from igx_lite.lab.files import read_json
from igx_lite.lab.provenance import typed_command
from igx_lite.lab.run_folder import RunFolderError, load_model
from igx_lite.lab.sweep import RunSpec
from igx_lite.viz.palette import method_color

PAPER_SECONDS = {  # seconds per run the paper reports (Intel Core i5-8265, 8 GB): experiment 1's runs
    "exp1": {"ICM": 18005, "I-Go-Explore": 15805},
    "exp2": {"ICM (long)": 18005, "I-Go-Explore (long)": 15805},  # the short ones: "little difference"
    "exp3": {"ICM": 18005, "I-Go-Explore (50 steps)": 15805},  # none for 10 steps
}
ROLES = (("prey", 0, "prey"), ("predator", 1, "predator_each"))
"""(role, index in the paper's (prey, predator) pair, key of the random-play baseline)."""


def interval(values, digits: int = 2) -> str:
    """'mean [low, high]' with a 95% t-interval over seeds; '(1 seed)' when there is only one."""
    m, h = ci95(values)
    if not np.isfinite(h):
        return f"{m:.{digits}f} (1 seed)"
    return f"{m:.{digits}f} [{m - h:.{digits}f}, {m + h:.{digits}f}]"


def provenance_of(summaries: list[dict]) -> dict:
    """Machines, commands, commits and the span of dates of a list of run summaries."""
    provs = [s["provenance"] for s in summaries]
    return {"machine": "; ".join(sorted({f"{p['machine']['cpu']} ({p['machine']['cores']} cores)" for p in provs})),
            "command": "; ".join(sorted({typed_command(p["command"]) for p in provs})),
            "commit": "; ".join(sorted({p["commit"] for p in provs})),
            "dates": f"{min(p['date'] for p in provs)} .. {max(p['date'] for p in provs)}"}


class Report(Verdicts):
    """The results of experiment ``name`` in ``data`` (default regime), ready to show."""

    def __init__(self, name: str, data: str | Path, regime: str = "default") -> None:
        self.name, self.data, self.regime = name, Path(data), regime
        self.exp = EXPERIMENTS[name]
        self.groups_needed = list(self.exp.columns.values())
        self.paper_seconds = PAPER_SECONDS.get(name, {})
        if not (self.data / regime / "results.json").exists():
            raise FileNotFoundError(f"{self.data / regime / 'results.json'} is missing: regenerate it with "
                                    f"`python -m igx_lite reproduce {name}`")
        self.results = load_results(self.data, regime)
        missing = [g for g in self.groups_needed if g not in self.results["groups"]]
        if missing:
            raise KeyError(f"{self.data / regime / 'results.json'} has no run group {missing}: regenerate it with "
                           f"`python -m igx_lite reproduce {name}`")
        self.groups = self.results["groups"]  # group -> {"seeds", "test_prey", ...}: one value per seed
        self.summaries = {g: [read_json(self.folder(g, s) / "summary.json", dict, "retrain the run")
                              for s in self.groups[g]["seeds"]] for g in self.groups_needed}
        self.baseline = read_json(self.data / "baseline" / "random_play.json", dict,
                                  "regenerate it with `python -m igx_lite reproduce baseline`")
        self.provenance = provenance_of([s for g in self.groups_needed for s in self.summaries[g]])
        self.cross: dict = {}

    # -- where things are ------------------------------------------------------------------------
    def folder(self, group: str, seed: int, regime: str | None = None) -> Path:
        return self.data / (regime or self.regime) / group / f"seed_{seed}"

    def random_play(self, group: str) -> dict:
        """Random play at the group's episode length ("long": 100 steps, "short": 20), 1000 episodes."""
        return self.baseline["results"][group.split("_")[0]]

    def describe(self) -> str:
        """Where the numbers come from: runs per group, machines, commands, commits, dates."""
        g = self.groups
        lines = [f"data/{self.regime}, this experiment: {sum(len(g[x]['seeds']) for x in self.groups_needed)} runs, "
                 + ", ".join(f"{x} {len(g[x]['seeds'])} seeds" for x in self.groups_needed)]
        lines += [f"  {key:8s} {self.provenance[key]}" for key in ("machine", "command", "commit", "dates")]
        prov, base = self.results["provenance"], self.baseline["provenance"]
        lines.append(f"results.json: `{prov['command']}`, commit {prov['commit']}, {prov['date']}")
        lines.append(f"random play: {self.baseline['what']}; commit {base['commit']}, {base['date']}")
        return "\n".join(lines)

    def columns_text(self) -> str:
        """The experiment's columns: run group, method, episode length, exploration steps, the paper's numbers;
        and the seeds of training, evaluation and test."""
        from igx_lite.train_config import EVAL_SEED, TEST_SEED

        lines = [f"{self.name}, the claim the kit records: {self.exp.claim!r}\n",
                 f"{'column':24s} {'run group':12s} {'method':6s} {'steps':>5s} {'explore':>7s} {'episodes':>8s} "
                 f"{'test':>4s} {'paper: prey':>11s} {'predator':>8s}"]
        for label, group in self.exp.columns.items():
            c = group_config(group, seed=0)
            explore = str(c.goexplore.explore_steps) if c.method == "igx" else "-"
            paper = self.exp.paper[label]
            numbers = f"{paper[0]:11.2f} {paper[1]:8.2f}" if paper else f"{'-':>11s} {'-':>8s}"
            lines.append(f"{label:24s} {group:12s} {c.method:6s} {c.game.max_steps:5d} {explore:>7s} {c.episodes:8d} "
                         f"{c.test_episodes:4d} {numbers}")
        lines.append(f"\nevaluation during training: every {c.eval_every} episodes, {c.eval_episodes} greedy episodes on "
                     f"seeds {EVAL_SEED:,} + j\ntest after training: {TEST_EPISODES} greedy episodes on held-out seeds "
                     f"{TEST_SEED:,} + j\ntraining episode k of run seed s resets with s * 1,000,000 + k")
        return "\n".join(lines)

    def gradient_steps_text(self) -> str:
        """Gradient steps per run in each MADDPG preset, at each of the experiment's episode lengths (interpretation 04.1)."""
        from igx_lite.experiments.paper import EPISODES
        from igx_lite.maddpg import PRESETS

        lines = []
        for steps in sorted({group_config(g, 0).game.max_steps for g in self.groups_needed}, reverse=True):
            env_steps = EPISODES * steps  # the policy's own steps in a run (exploration phases not counted)
            for preset, cfg in PRESETS.items():
                # gradient steps of a run whose buffer grows one row per step (MADDPG, ICM); I-Go-Explore's
                # exploration phases fill the buffer sooner, so its first update comes a little earlier
                updates = env_steps // cfg.update_every - (cfg.warmup - 1) // cfg.update_every
                lines.append(f"{EPISODES} x {steps:3d} steps, preset {preset:8s} (update_every = {cfg.update_every:3d}, "
                             f"batch {cfg.batch_size}): {updates:6,d} gradient steps")
        lines.append(f"paper: 18,005 s per ICM run of {EPISODES * 100:,} steps = {18005 / (EPISODES * 100) * 1e3:.0f} ms "
                     "per environment step")
        return "\n".join(lines)

    # -- tables ----------------------------------------------------------------------------------
    def caption(self, what: str, provenance: dict | None = None, groups: dict | None = None) -> str:
        groups, provenance = groups or self.groups, provenance or self.provenance
        seeds = sorted({len(groups[g]["seeds"]) for g in self.groups_needed if g in groups})
        count = " or ".join(map(str, seeds)) + (" seed" if seeds == [1] else " seeds") + " per column"
        count += "" if all(g in groups for g in self.groups_needed) else " where produced"
        return (f"**{self.name}, {what}.** Mean [95% t-interval] over seeds ({count}) of each seed's mean return. "
                f"Machine: {provenance['machine']}. Command: `{provenance['command']}`. "
                f"Commit {provenance['commit']}; trained {provenance['dates']}.\n\n")

    def table(self, key: str = "test", groups: dict | None = None) -> str:
        """A markdown table: per column, the paper's, our and random play's prey and predator returns."""
        groups = groups or self.groups
        lines = ["| column, run group | seeds | prey: paper | prey: ours | prey: random play | predator (each): paper "
                 "| predator (each): ours | predator (each): random play | s / run: ours | s / run: paper |",
                 "|---" * 10 + "|"]
        for label, group in self.exp.columns.items():
            paper, r = self.exp.paper[label], self.random_play(group)
            rand = [f"{r[k]['mean']:.2f} [{r[k]['ci95'][0]:.2f}, {r[k]['ci95'][1]:.2f}]" for k in ("prey", "predator_each")]
            ref = [f"{v:.2f}" for v in paper] if paper else ["-", "-"]
            seconds = f"{self.paper_seconds[label]:,}" if label in self.paper_seconds else "-"
            if group not in groups:
                lines.append(f"| {label}, `{group}` | 0 | {ref[0]} | not yet produced | {rand[0]} | {ref[1]} | "
                             f"not yet produced | {rand[1]} | - | {seconds} |")
                continue
            g = groups[group]
            lines.append(f"| {label}, `{group}` | {len(g['seeds'])} | {ref[0]} | {interval(g[f'{key}_prey'])} | "
                         f"{rand[0]} | {ref[1]} | {interval(g[f'{key}_predator'])} | {rand[1]} | "
                         f"{np.mean(g['train_seconds']):,.1f} | {seconds} |")
        return "\n".join(lines)

    def split(self) -> str:
        """What the test returns are made of: contacts and the prey's boundary penalty, ours and random play's."""
        lines = [f"{'column':24s} {'contacts / episode':>19s} {'prey boundary penalty / episode':>32s}  "
                 "(test; mean over seeds)"]
        for label, group in self.exp.columns.items():
            contacts = np.mean([s["test"]["contacts_per_episode"] for s in self.summaries[group]])
            penalty = np.mean([s["test"]["prey_boundary_penalty"] for s in self.summaries[group]])
            r = self.random_play(group)
            lines.append(f"{label:24s} {contacts:19.2f} {penalty:32.2f}   random play ({r['max_steps']} steps): "
                         f"{r['contacts_per_episode']['mean']:.2f}, {r['prey_boundary_penalty']['mean']:.2f}")
        return "\n".join(lines)

    def paper_split(self) -> str:
        """The paper's numbers split the same way (a predator's return is 10 x the contacts), against random play."""
        lines = ["the paper's numbers, split the same way, against random play at the same episode length:"]
        for label, group in self.exp.columns.items():
            if self.exp.paper[label] is None:
                continue
            prey, predator = self.exp.paper[label]
            r = self.random_play(group)
            lines.append(f"  {label:24s} contacts {predator / 10:5.2f} (random {r['contacts_per_episode']['mean']:.2f}), "
                         f"prey penalty {-prey - predator:7.2f} (random {r['prey_boundary_penalty']['mean']:.2f}); "
                         f"prey {prey:8.2f}: {'below' if prey < r['prey']['mean'] else 'above'} random play's "
                         f"{r['prey']['mean']:.2f}")
        return "\n".join(lines)

    def settings(self, group: str) -> list[dict]:
        """Each seed's tests.json settings (what reproduce wrote beside summary.json)."""
        return [json.loads((self.folder(group, s) / "tests.json").read_text())["settings"]
                for s in self.groups[group]["seeds"]]

    def settings_table(self) -> str:
        """Per column and test setting (igx_lite.lab.run_folder.TEST_SETTINGS): each seed's prey return, and the means."""
        from igx_lite.lab.run_folder import TEST_SETTINGS

        lines = [f"{'column':14s} {'setting':18s} {'prey return per seed':>44s} {'boundary penalty':>17s} "
                 f"{'contacts':>9s}  (means)"]
        for label, group in self.exp.columns.items():
            tested = self.settings(group)
            for setting in TEST_SETTINGS:
                prey = [t[setting]["prey"] for t in tested]
                penalty = np.mean([t[setting]["prey_boundary_penalty"] for t in tested])
                contacts = np.mean([t[setting]["contacts_per_episode"] for t in tested])
                lines.append(f"{label:14s} {setting:18s} {', '.join(f'{v:7.1f}' for v in prey):>44s} {penalty:17.1f} "
                             f"{contacts:9.2f}")
        lines.append("\nthe paper's prey: " + ", ".join(f"{label} {v[0]:.2f}" for label, v in self.exp.paper.items() if v))
        return "\n".join(lines)

    # -- cross-play ------------------------------------------------------------------------------
    def play_cross(self, episodes: int, test_seed: int) -> None:
        """cross_play (notebook 01) of each seed's trained team, every group, on the first ``episodes`` test seeds;
        with all the test's episodes, checked against the runs' own test (greedy play on the same seeds)."""
        from igx_lite.evaluate import cross_play

        for group in self.groups_needed:
            self.cross[group] = []
            for seed in self.groups[group]["seeds"]:
                trainer = load_model(self.folder(group, seed))  # networks only: no buffer, no archive
                self.cross[group].append(cross_play(trainer.eval_game, trainer.learner,
                                                    range(test_seed, test_seed + episodes)))
            if episodes == TEST_EPISODES:
                for c, s in zip(self.cross[group], self.summaries[group]):
                    for key in ("contacts_per_episode", "prey_boundary_penalty"):
                        assert np.isclose(c["trained_vs_trained"][key], s["test"][key]), (group, key)

    def pairing(self, group: str, name: str, key: str) -> list[float]:
        return [c[name][key] for c in self.cross[group]]  # (seeds,)

    def cross_table(self) -> str:
        lines = [f"{'column':24s} {'contacts/episode: trained predators':>36s} {'prey penalty/episode: trained prey':>35s}",
                 f"{'':24s} {'vs random prey':>36s} {'among random predators':>35s}"]
        for label, group in self.exp.columns.items():
            c = interval(self.pairing(group, "trained_predators_vs_random_prey", "contacts_per_episode"))
            b = interval(self.pairing(group, "random_predators_vs_trained_prey", "prey_boundary_penalty"))
            r = self.cross[group][0]["random_vs_random"]
            lines.append(f"{label:24s} {c:>36s} {b:>35s}   random vs random: {r['contacts_per_episode']:.2f} contacts, "
                         f"penalty {r['prey_boundary_penalty']:.2f}")
        return "\n".join(lines)

    # -- the per-step regime ---------------------------------------------------------------------
    def per_step(self) -> tuple[dict, list, int]:
        """Finished per-step runs of this experiment's groups: (results by group, their summaries, unfinished count)."""
        specs, summaries, started = [], [], 0
        for group in self.groups_needed:
            for folder in sorted((self.data / "per-step" / group).glob("seed_*")):
                if not folder.name[len("seed_"):].isdigit():
                    continue
                spec = RunSpec(group_config(group, int(folder.name.split("_")[1]), "per-step"), folder)
                try:
                    finished = spec.finished  # also checks that the folder holds this very configuration
                except RunFolderError as err:
                    print(f"skipped: {err}")
                    continue
                if finished:
                    specs.append(spec)
                    summaries.append(json.loads((folder / "summary.json").read_text()))
                else:
                    started += 1
        return (group_results(specs, summaries) if specs else {}), summaries, started

    def per_step_text(self, planned_seeds: int) -> tuple[str, str | None]:
        """What the per-step regime holds so far, and (when it holds runs) its table as markdown."""
        per_step, summaries, started = self.per_step()
        planned, finished = len(self.groups_needed) * planned_seeds, len(summaries)
        command = f"python -m igx_lite reproduce {self.name} --preset per-step --seeds {planned_seeds}"
        if not per_step:
            return (f"per-step regime: not yet produced ({finished} of {planned} runs finished, {started} unfinished); "
                    f"regenerate with `{command}`"), None
        counts = ", ".join(f"{g}: {len(per_step[g]['seeds']) if g in per_step else 0} seed(s)" for g in self.groups_needed)
        text = (f"per-step regime: {finished} of {planned} runs finished ({started} unfinished); {counts}\n"
                f"(re)generate the rest with `{command}` (finished runs are skipped)")
        table = (self.caption("per-step regime, test returns (only the runs that exist)", provenance_of(summaries), per_step)
                 + self.table(groups=per_step))
        return text, table

    # -- figures ---------------------------------------------------------------------------------
    def plot_seeds(self, columns=None, positions=None, width: float = 0.3, xlabel: str | None = None):
        """Each seed's test return as a dot, our mean with its 95% interval, the paper's run and random play."""
        columns = list(self.exp.columns) if columns is None else list(columns)
        positions = list(range(len(columns))) if positions is None else positions
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
        rng = np.random.default_rng(0)  # horizontal jitter of the dots, nothing else
        for ax, (role, k, rkey) in zip(axes, ROLES):
            for n, (x, label) in enumerate(zip(positions, columns)):
                group = self.exp.columns[label]
                values = np.array(self.groups[group][f"test_{role}"])  # (seeds,)
                m, h = ci95(values)
                ax.scatter(x + rng.uniform(-width, width, len(values)), values, s=18, alpha=0.7,
                           color=method_color(label), label=None if n else "ours: one seed (method's colour)")
                ax.errorbar(x, m, yerr=h, fmt="o", color="black", capsize=4, label=None if n else "ours: mean, 95% CI")
                if self.exp.paper[label]:
                    ax.hlines(self.exp.paper[label][k], x - width, x + width, color="red", lw=2,
                              label=None if n else "paper (one run)")
                ax.hlines(self.random_play(group)[rkey]["mean"], x - 1.3 * width, x + 1.3 * width, color="grey",
                          ls=":", lw=2, label=None if n else "random play")
            ax.set_xticks(positions, [label.replace(" (", "\n(") for label in columns], fontsize=8)
            ax.set(title=f"{role}{' (each)' if role == 'predator' else ''}: test return", xlabel=xlabel)
            ax.margins(y=0.08)
        axes[0].set_yscale("symlog", linthresh=10)
        axes[0].set_ylabel(f"mean return over {TEST_EPISODES} test episodes")
        axes[1].legend(fontsize=7)
        n = sorted({len(self.groups[self.exp.columns[c]]["seeds"]) for c in columns})
        fig.suptitle(f"{self.name}, {self.regime} regime, {' or '.join(map(str, n))} seeds per column; "
                     f"{self.provenance['machine']}", fontsize=8)
        fig.tight_layout()
        return fig

    def figure_paths(self) -> list[Path]:
        return [self.data / self.regime / "figures" / f"{self.name}_{kind}.png" for kind in ("returns", "intrinsic")]

    def recordings(self, root: Path) -> str:
        lines = []
        for label, group in self.exp.columns.items():
            path = self.data / self.regime / "recordings" / f"{group}.rrd"
            where = path.relative_to(root)
            lines.append(f"{label:24s} {where}  {path.stat().st_size / 1e6:5.2f} MB   open: .venv/bin/rerun {where}"
                         if path.exists() else
                         f"{label:24s} {where} not yet produced: `python -m igx_lite reproduce {self.name}`")
        return "\n".join(lines)
