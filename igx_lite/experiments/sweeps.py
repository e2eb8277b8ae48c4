"""``python -m igx_lite reproduce``: run the experiments, then tables, figures and recordings.

The tables themselves are :mod:`igx_lite.experiments.tables`.

Every run lands in ``<out>/<preset>/<group>/seed_<k>`` (metrics.csv, summary.json
with provenance, model.pt). A sweep started again skips finished runs and resumes
unfinished ones from their checkpoints. When the runs are done, it writes
``<out>/<preset>/results.json`` (every table, with the seeds' numbers),
``results.md`` (the tables as text), ``figures/*.png`` and ``recordings/*.rrd``; results.json
comes last and says ``"complete": true``. Each is rewritten only when what it is computed from changed (a
table or figure when its bytes would differ; a recording when the model it shows changed), and results.json
carries the provenance of the runs it summarises: ``reproduce`` on complete runs leaves a checkout as it was. A sweep holds the lock of
``<out>/<preset>`` (:func:`igx_lite.lab.files.folder_lock`) from its checks to its last file, so results.json is
merged by one writer at a time; each run holds its own folder's lock.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from igx_lite.errors import ConfigError
from igx_lite.experiments.paper import EXPERIMENTS, group_config, group_regime, groups_of
from igx_lite.experiments.tables import TABLE_KEYS, experiment_text, format_table, group_results
from igx_lite.lab.files import (atomic_write_json, check_output_folder, drawn_from, folder_lock, note_drawn, read_json,
                               remove_temporaries, shown, write_if_changed, write_record)
from igx_lite.lab.provenance import provenance, runs_provenance
from igx_lite.lab.run_folder import RunFolderError, evaluate_settings, read_metrics, read_summary
from igx_lite.lab.sweep import RunSpec, run_all
from igx_lite.maddpg import MADDPGConfig
from igx_lite.train_config import MAX_SEED

RESULTS = "results.json"

RECORDED_EPISODES = 10
"""Test episodes recorded per run group (seed 0's trained policy)."""
FIGURE_DPI = 90
"""Resolution of the figures under figures/."""


def smoke_config(config):
    """A tiny version of a run, for tests: a few short episodes and small networks."""
    return dataclasses.replace(
        config, episodes=4, eval_every=2, eval_episodes=1, test_episodes=2, checkpoint_every=2,
        game=dataclasses.replace(config.game, max_steps=min(config.game.max_steps, 10)),
        # Small networks that still learn a little: a few gradient steps per run at either cadence.
        maddpg=MADDPGConfig(hidden=8, batch_size=16, warmup=16, update_every=min(config.maddpg.update_every, 4)),
        goexplore=dataclasses.replace(config.goexplore, explore_steps=min(config.goexplore.explore_steps, 5)),
    )


def specs_for(names, seeds: int, preset: str, out: Path, smoke: bool) -> list[RunSpec]:
    specs = []
    for seed in range(seeds):  # seed by seed: a sweep stopped early still compares every method
        for group in groups_of(names):
            config = group_config(group, seed, preset)
            if smoke:
                config = smoke_config(config)
            command = f"python -m igx_lite reproduce {' '.join(names)} --seeds {seeds} --preset {preset}"
            folder = out / group_regime(group, preset) / group / f"seed_{seed}"  # live MADDPG = the paper's
            specs.append(RunSpec(config, folder, command + (" --smoke" if smoke else "")))
    return specs


def plan(names, seeds: int, preset: str, out: str | Path, smoke: bool) -> list[RunSpec]:
    """The sweep's runs, with everything that would stop it checked before any work: ``--seeds``,
    ``--out``, the folder's results.json, and every finished run's summary."""
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEED + 1:
        raise ConfigError(f"--seeds {seeds!r} is not allowed: expected an integer in 1..{MAX_SEED + 1} "
                          f"(run seeds are 0..{MAX_SEED})")
    out = Path(out)
    check_output_folder(out)
    read_results(out / preset, seeds, smoke)
    specs = specs_for(names, seeds, preset, out, smoke)
    for spec in specs:
        spec.finished  # a damaged or foreign run folder is named now, not after hours of training
    return specs


def read_results(folder: Path, seeds: int, smoke: bool) -> dict:
    """The results.json already in ``folder`` ({} if none), checked to be of the same seeds and smoke flag."""
    path = folder / RESULTS
    if not path.exists():
        return {}
    old = read_json(path, dict, "delete it (the runs stay; reproduce writes it again), or choose another --out")
    if old.get("smoke") != smoke or old.get("seeds") != seeds:
        raise RunFolderError(
            f"{folder} holds results of {old.get('seeds')} seeds{' (smoke)' if old.get('smoke') else ''}; "
            f"this call asks for {seeds}{' (smoke)' if smoke else ''}: use the same --seeds, or another --out"
        )
    if not isinstance(old.get("groups", {}), dict) or not isinstance(old.get("experiments", []), list):
        raise RunFolderError(f"{path} is damaged (no groups or experiments): delete it, reproduce writes it again")
    return old


def reproduce(names=tuple(EXPERIMENTS), seeds: int = 5, preset: str = "default", out: str | Path = "data",
              workers: int = 2, smoke: bool = False, progress: bool = True, record: bool = True, executor=None,
              batch_seeds: int | None = 1) -> dict:
    """Run every run the named experiments need (skipping finished ones; on ``executor``, else a local
    process pool of ``workers``; ``batch_seeds``: as :func:`~igx_lite.lab.sweep.run_all`), then write the results."""
    out = Path(out)
    folder = out / preset
    plan(names, seeds, preset, out, smoke)
    with folder_lock(folder, "reproduce"):
        remove_temporaries(folder)  # what a killed sweep left half-written
        for sub in ("figures", "recordings"):
            if (folder / sub).is_dir():
                remove_temporaries(folder / sub)
        specs = plan(names, seeds, preset, out, smoke)  # again, under the lock
        summaries = run_all(specs, workers=workers, executor=executor, progress=progress, batch_seeds=batch_seeds)
        for spec in tqdm(specs, desc="test settings", unit="run", disable=not progress):
            evaluate_settings(spec.out, spec.command)  # each finished run under every TEST_SETTINGS setting, once
        groups = group_results(specs, summaries)
        tables = {n: {key: format_table(n, groups, key) for key in TABLE_KEYS} for n in names}
        # Merge with the results of other experiments already in the folder, so that reproducing one
        # experiment does not drop the others' tables.
        old = read_results(folder, seeds, smoke)
        experiments = [n for n in EXPERIMENTS if n in names or n in old.get("experiments", [])]
        merged = {**old.get("groups", {}), **groups}
        record_json = {"preset": preset, "seeds": seeds, "smoke": smoke, "experiments": experiments, "groups": merged,
                       # who trained the runs of every table here, and where: the same on any machine that rebuilds it
                       "provenance": runs_provenance([read_summary(run) for run in group_folders(out, preset, merged)])}
        text = "\n\n".join(experiment_text(n, merged) for n in record_json["experiments"])
        write_if_changed(folder / "results.md", (text + "\n").encode())  # each output rewritten only if it changed
        write_figures(names, specs, folder)
        if record:
            write_recordings(specs, folder)
        # Last: a results.json that says complete is never beside missing tables, figures or recordings.
        record_json.update(complete=True)
        write_record(folder / RESULTS, record_json)
    for t in tables.values():
        print(t["test"] + "\n\n" + t["test_full"] + "\n")
    return record_json


def group_folders(out: Path, preset: str, groups: dict) -> list[Path]:
    """The run folders of ``groups`` (results.json's: group -> {"seeds": [...], ...}) where :func:`specs_for`
    places them (a group shared with another regime lives in that regime's folder)."""
    return [out / group_regime(group, preset) / group / f"seed_{seed}"
            for group, values in sorted(groups.items()) for seed in values["seeds"]]


def save_figure(fig, path: Path) -> None:
    """A matplotlib figure written as PNG like every other result: whole, or not at all, and only when its
    pixels or metadata changed (the same runs draw the same bytes)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=FIGURE_DPI, metadata={"Software": None})
    write_if_changed(path, buffer.getvalue())


def write_figures(names, specs: list[RunSpec], folder: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from igx_lite.experiments.figures import plot_experiment, plot_intrinsic

    by_group: dict = {}
    for spec in specs:
        by_group.setdefault(spec.out.parent.name, []).append(read_metrics(spec.out))
    (folder / "figures").mkdir(parents=True, exist_ok=True)
    for name in names:
        exp = EXPERIMENTS[name]
        fig = plot_experiment(exp, {label: by_group[g] for label, g in exp.columns.items()})
        save_figure(fig, folder / "figures" / f"{name}_returns.png")
        fig = plot_intrinsic(exp, {label: by_group[g] for label, g in exp.columns.items()})
        if fig is not None:
            save_figure(fig, folder / "figures" / f"{name}_intrinsic.png")
    import matplotlib.pyplot as plt

    plt.close("all")


def write_recordings(specs: list[RunSpec], folder: Path) -> None:
    """The recordings of seed 0's trained policy for every group of this regime (:func:`draw_group`), each drawn
    only when missing or when its model changed (:func:`igx_lite.lab.files.drawn_from`)."""
    from igx_lite.lab.run_folder import MODEL

    for spec in specs:
        if spec.config.seed != 0 or spec.out.parent.parent != folder:  # shared runs are recorded where they live
            continue
        name = spec.out.parent.name
        if not all(drawn_from(target, [spec.out / MODEL]) for target in group_recordings(folder, name)):
            draw_group(spec.out, folder, name)


def group_recordings(folder: Path, name: str) -> list[Path]:
    """A run group's two recordings in the regime ``folder``: its test episodes, and the same under full view."""
    return [folder / "recordings" / f"{name}.rrd", folder / "recordings" / f"{name}_full_view.rrd"]


def draw_group(run: Path, folder: Path, name: str) -> list[Path]:
    """Draw group ``name``'s recordings (:func:`group_recordings`) from the run folder ``run`` and note the model
    they were drawn from; returns them."""
    from igx_lite.lab.run_folder import MODEL

    targets = group_recordings(folder, name)
    write_group_recordings(run, targets, f"{folder.name}/{name}")
    for target in targets:
        note_drawn(target, [run / MODEL])
    return targets


def write_group_recordings(run: Path, targets: list[Path], recording_id: str) -> None:
    """Two recordings of the trained policy in the run folder ``run``, each of RECORDED_EPISODES test episodes
    (test seeds from TEST_SEED on): ``targets[0]`` under the run's own test observations and greedy actions, with
    its curiosity where it has one; ``targets[1]`` under full observability with sampled actions, the episodes
    that the run's ``full_view_sampled`` test plays (the same random stream, ``Trainer.test``)."""
    from igx_lite.env import TagGame
    from igx_lite.lab.run_folder import load_model
    from igx_lite.rollout import play_episode
    from igx_lite.train_config import TEST_SEED
    from igx_lite.viz.curiosity_maps import play_with_curiosity
    from igx_lite.viz.recording import write_episodes

    trainer = load_model(run)
    game = trainer.eval_game
    seeds = range(TEST_SEED, TEST_SEED + RECORDED_EPISODES)
    if trainer.curiosity is not None:
        traces = [play_with_curiosity(game, trainer.learner, trainer.curiosity, s) for s in seeds]
    else:
        traces = [play_episode(game, trainer.learner.act, s) for s in seeds]
    write_episodes(targets[0], game.scene(), traces, recording_id=recording_id)
    # The paper's test setting as read in notebook 04: every agent sees everything, actions sampled.
    full = TagGame(dataclasses.replace(trainer.config.game, view_radius=None))
    rng = np.random.default_rng([trainer.config.seed, 4])  # the stream Trainer.test(actions="sampled") uses
    traces = [play_episode(full, lambda obs: trainer.learner.act(obs, rng), s) for s in seeds]
    write_episodes(targets[1], full.scene(), traces, recording_id=f"{recording_id}_full_view")


def redraw_recordings(out: str | Path = "data", regimes=("default", "live", "per-step")) -> list[Path]:
    """Draw every committed episode recording again from its run's model (``out/<regime>/<group>/seed_0``), for
    every group with a model, whatever ``sources.json`` says: after a change to how recordings are drawn, where
    no model changed. The training recording and experiment 4's are drawn by their own writers
    (:func:`write_training_recording`, :func:`igx_lite.experiments.exp4.write_exp4_recordings`). Returns the
    files written."""
    from igx_lite.lab.run_folder import MODEL

    written = []
    for regime in regimes:
        folder = Path(out) / regime
        for model in sorted(folder.glob(f"*/seed_0/{MODEL}")):
            written += draw_group(model.parent, folder, model.parent.parent.name)
    return written


def load_results(out: str | Path = "data", preset: str = "default") -> dict:
    return read_json(Path(out) / preset / RESULTS, dict, "run reproduce again to write it")


TRAINING_RECORDING = ("long_igx50", 0, 25)
"""The training run recorded for readers (group, seed, every how many episodes an episode is kept):
experiment 1's I-Go-Explore, seed 0, the run notebook 03 measures detachment on."""


def write_training_recording(out: str | Path = "data", preset: str = "default", progress: bool = True,
                             smoke: bool = False) -> Path:
    """Train ``TRAINING_RECORDING``'s run again with a TrainingRecorder and write
    ``out/<preset>/recordings/training_<group>.rrd`` (skipped when it exists), with its provenance beside it
    (``training_<group>.json``). The run is the committed one (same config and seed). On the machine that
    trained the committed run its metrics must equal that run's metrics.csv, which is checked; on another
    CPU floating-point results differ in the last bits and a learning run amplifies them, so the recording
    is then a run of the same configuration and seed, and its provenance says so."""
    from igx_lite.lab.provenance import cpu_model
    from igx_lite.train import Trainer
    from igx_lite.viz.training_recording import TrainingRecorder

    group, seed, every = TRAINING_RECORDING
    path = Path(out) / preset / "recordings" / f"training_{group}.rrd"
    if path.exists():
        return path
    config = group_config(group, seed, preset)
    config = smoke_config(config) if smoke else config
    trainer, recorder = Trainer(config), TrainingRecorder(every=2 if smoke else every)
    trainer.train(progress=progress, on_episode=recorder)
    committed = Path(out) / preset / group / f"seed_{seed}"
    same, note = None, "no committed run to compare with"
    if (committed / "metrics.csv").exists():  # the recording shows the very run whose numbers are committed
        rows = read_metrics(committed)
        same = len(rows) == len(trainer.metrics) and all(
            np.isclose(r[k], m[k], equal_nan=True) for r, m in zip(rows, trainer.metrics) for k in r if k != "seconds")
        theirs = read_json(committed / "summary.json", dict, "")["provenance"]["machine"]["cpu"]
        if same:
            note = f"the committed run {committed}: its metrics, identical"
        elif theirs == cpu_model():
            raise RunFolderError(f"the recorded run differs from {committed}, trained on this same CPU ({theirs}): "
                                 "its metrics.csv is from another code version; reproduce it first")
        else:
            note = (f"the configuration and seed of {committed}, retrained on {cpu_model()}; the committed run was "
                    f"trained on {theirs}, and its metrics differ from this run's (floating point across CPUs)")
    path.parent.mkdir(parents=True, exist_ok=True)
    written = recorder.write(path, trainer)
    record = provenance(["python", "-m", "igx_lite", "reproduce", "recording", "--preset", preset],
                        run=note, same_as_committed=same, episodes_kept=recorder.episodes)
    atomic_write_json(path.with_suffix(".json"), record)
    print(f"wrote {written} ({written.stat().st_size / 1e6:.1f} MB, {len(recorder.traces)} training episodes kept): {note}")
    return written


def rerun_experiment(name: str, runs: Path, smoke: bool, rerun: bool, seeds: int, preset: str) -> dict | None:
    """The notebooks' "running it yourself" cell: under test (``smoke``) the whole path, tiny, in a temporary
    folder, its numbers labelled as meaningless; with ``rerun`` the experiment trained again into ``runs``
    (:func:`igx_lite.lab.files.runs_folder`); else only the command that would do it."""
    import shutil
    import tempfile

    if smoke:
        out = Path(tempfile.mkdtemp(prefix=f"igx_{name}_smoke_"))
        print("SMOKE RUN (make test): a few tiny runs, to prove the path works; its numbers mean nothing.\n")
        result = reproduce((name,), seeds=2, out=out, smoke=True, workers=1, progress=False)
    elif rerun:
        out = runs
        result = reproduce((name,), seeds=seeds, preset=preset, out=out, workers=2)
    else:
        where = shown(runs)
        print(f"RERUN = False: nothing trained. Set RERUN = True in the parameters to train {name} again "
              f"({seeds} seeds, preset {preset}) into {where}/{preset}/; the command line does the same:\n"
              f"    python -m igx_lite reproduce {name} --seeds {seeds} --preset {preset} --out {where}")
        return None
    print(format_table(name, result["groups"], "train"))  # reproduce printed the test tables
    print(f"\nwrote {sorted(p.name for p in (out / result['preset']).iterdir())} under {out / result['preset']}")
    if smoke:
        shutil.rmtree(out)
    return result
