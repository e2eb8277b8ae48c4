"""A run folder: what ``python -m igx_lite train ... --out DIR`` writes.

    DIR/metrics.csv      one row per evaluation (returns, losses, wall time)
    DIR/checkpoint.pt    everything needed to resume (written atomically), deleted once the run finishes
    DIR/model.pt         the trained policies (and curiosity modules) alone, no optimiser state
    DIR/summary.json     written last: method, seed, episodes, steps, train_seconds,
                         test returns, exploration diagnostics, the config, provenance
    DIR/tests.json       the trained policies tested in other settings (TEST_SETTINGS),
                         written on demand by :func:`evaluate_settings` (``reproduce`` does)

A folder with ``summary.json`` holds a finished run; one with a checkpoint and no summary,
an unfinished run that ``resume=True`` continues exactly. A finished run needs no checkpoint
(replay buffer, critics and optimiser state: tens of MB), so it is deleted after the summary is written. While a run writes, it holds
the folder's lock (``DIR/.lock``, :mod:`igx_lite.lab.files`): a second writer is refused.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

from igx_lite.checkpoint import (CheckpointError, FileError, atomic_write_bytes, config_differences, load_checkpoint,
                                 save_checkpoint)
from igx_lite.diagnostics import intrinsic_ratio
from igx_lite.errors import ConfigError
from igx_lite.evader import FrozenPolicy, fixed_prey
from igx_lite.lab.batched import BatchTrainer, check_batch, detached
from igx_lite.lab.files import (atomic_write_json, check_output_folder, folder_lock, input_path, input_root, read_json,
                                remove_temporaries)
from igx_lite.lab.memory import check_fits
from igx_lite.lab.provenance import provenance
from igx_lite.train import Trainer
from igx_lite.train_config import TrainConfig

CHECKPOINT, METRICS, SUMMARY, MODEL, TESTS = "checkpoint.pt", "metrics.csv", "summary.json", "model.pt", "tests.json"
TEST_SETTINGS = {
    "train_view_greedy": ("train", "greedy"),
    "full_view_sampled": (None, "sampled"),
    "full_view_greedy": (None, "greedy"),
}
"""Name -> (view radius, actions) of the test settings every run is tabled under: the training
observations with greedy actions (the kit's test), and full observability (the view radius removed),
sampled or greedy: the reading of the paper's "different setting from the training" that matches
the order of magnitude of its prey column (interpretation 04.2)."""


class RunFolderError(FileError):
    """The output folder holds something that this run must not overwrite, or cannot read."""


def read_summary(out: Path) -> dict:
    """The finished run's summary in ``out``, checked to hold a readable config."""
    remedy = f"delete it to finish the run again from {out / CHECKPOINT}, or move {out} away"
    try:
        summary = read_json(out / SUMMARY, dict, remedy)
        config = TrainConfig.normalised(summary["config"])
    except FileError as err:
        raise RunFolderError(str(err)) from None
    except (KeyError, TypeError, ValueError, AttributeError) as err:  # ConfigError is a ValueError
        raise RunFolderError(f"{out / SUMMARY} holds no readable run config ({type(err).__name__}: {err}): "
                             f"{remedy}") from None
    return {**summary, "config": config}


def read_metrics(out: Path) -> list[dict]:
    """The rows of ``out/metrics.csv``, every value a number."""
    path = out / METRICS
    try:
        with open(path, newline="") as f:
            rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
        if not rows or any(None in r for r in rows):
            raise ValueError("no rows" if not rows else "a row longer than the header")
    except OSError as err:
        raise RunFolderError(f"cannot read {path}: {err.strerror or err}") from None
    except (ValueError, TypeError, UnicodeDecodeError, csv.Error) as err:
        raise RunFolderError(f"{path} is damaged ({type(err).__name__}: {err}): "
                             f"delete {out / SUMMARY} and resume the run to write it again, or retrain it") from None
    return rows


def check_same_run(config: TrainConfig, out: Path, stored: dict) -> None:
    """Refuse a folder whose finished run has another config than ``config``, naming the differences."""
    if stored != config.to_dict():
        diff = ", ".join(sorted(config_differences(stored, config.to_dict(), "in the folder")))
        raise RunFolderError(f"{out} holds a finished run of another configuration (differing: {diff}); "
                             "use the same options, or choose another --out")


def write_metrics(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(path, text.getvalue().encode())


def trainer_for(config: TrainConfig, checkpoint: Path | None = None) -> Trainer:
    """A trainer for ``config``, resumed from ``checkpoint`` where one is given, handed its fixed agents (a
    frozen prey's model read where the lab finds the files a config names: :func:`igx_lite.lab.files.input_path`,
    the shipped copy on a cluster's worker)."""
    fixed = fixed_prey(config, input_root())
    return Trainer(config, fixed) if checkpoint is None else Trainer.resume(config, checkpoint, fixed)


def check_prey_model(config: TrainConfig) -> None:
    """A frozen prey's model file, checked before any work: there, and a model igx_lite wrote."""
    if config.prey_model is None:
        return
    path = input_path(config.prey_model)
    if not path.is_file():
        raise ConfigError(f"prey_model = {config.prey_model!r} is not allowed: no such file (relative paths "
                          f"start at {input_root()})")
    FrozenPolicy(str(path), config.game.n_predators)  # a file that is not a model is named now


def train_run(config: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True,
              command: list[str] | str | None = None) -> dict:
    """Train (or resume) one run into ``out``, holding its lock; returns the summary."""
    out = Path(out)
    check_run_folder(config, out, resume)
    with folder_lock(out, "run"):
        check_run_folder(config, out, resume)  # again: another writer may have finished it meanwhile
        remove_temporaries(out)  # writes a killed run left half-done
        if (out / SUMMARY).exists():  # finished: nothing to resume, nothing to rewrite
            read_metrics(out)
            (out / CHECKPOINT).unlink(missing_ok=True)  # a kill fell between the summary and the deletion
            return json.loads((out / SUMMARY).read_text())
        return _train(config, out, resume, progress, command)


def check_run_folder(config: TrainConfig, out: Path, resume: bool) -> None:
    """Everything about ``out`` (and the machine) that would stop the run, checked before any work."""
    check_fits(config)
    check_output_folder(out)
    check_prey_model(config)  # before the run's folder exists
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out {out} is a file; expected a folder")
    checkpoint = out / CHECKPOINT
    if (out / SUMMARY).exists():
        if not resume:
            raise RunFolderError(f"{out} already holds a finished run ({SUMMARY}); choose another --out")
        check_same_run(config, out, read_summary(out)["config"])
        return
    if resume and not checkpoint.exists():
        raise RunFolderError(f"nothing to resume in {out}: it holds no {CHECKPOINT}")
    if checkpoint.exists() and not resume:
        raise RunFolderError(f"{out} holds an unfinished run ({CHECKPOINT}); pass --resume to continue it")


def _train(config: TrainConfig, out: Path, resume: bool, progress: bool, command) -> dict:
    checkpoint = out / CHECKPOINT
    trainer = trainer_for(config, checkpoint if resume and checkpoint.exists() else None)
    resumed_at = trainer.episode

    def save(t: Trainer) -> None:
        t.save(checkpoint)
        write_metrics(out / METRICS, t.metrics)

    trainer.train(on_checkpoint=save, progress=progress)
    return finish_run(trainer, out, resumed_at, command)


def finish_run(trainer: Trainer, out: Path, resumed_at: int, command, test: dict | None = None,
               batch: list[int] | None = None) -> dict:
    """Write a trained run's metrics, model.pt and summary.json (``test``: its test, when played elsewhere;
    ``batch``: the seeds it trained beside, named in its provenance), then remove its checkpoint; returns the
    summary."""
    config, checkpoint = trainer.config, out / CHECKPOINT
    write_metrics(out / METRICS, trainer.metrics)  # also when a kill fell between checkpoint and metrics
    # The policies (and curiosity modules) alone: no critics, targets or optimiser state.
    # Cloned: a batched run's parameters are views of its batch's stack, and saving a view saves the stack.
    model = {"config": config.to_dict(), "actors": detached(trainer.learner.actors.state_dict())}
    if trainer.curiosity is not None:
        model["curiosity"] = detached(trainer.curiosity.state_dict(optimiser=False))
    save_checkpoint(out / MODEL, model)
    summary = {
        "method": config.method,
        "seed": config.seed,
        "episodes": config.episodes,
        "steps": config.game.max_steps,
        "train_seconds": round(trainer.train_seconds, 3),
        "env_steps": trainer.env_steps,
        "explore_steps": trainer.explore_steps,
        **({"explore_phases": trainer.explorer.phases} if trainer.explorer is not None else {}),
        "updates": trainer.updates,
        "test": trainer.test() if test is None else test,
        "exploration": exploration_summary(trainer),
        "resumed_at_episode": resumed_at or None,
        "config": config.to_dict(),
        "provenance": provenance(command or "igx_lite.lab.run_folder.train_run", threads=config.threads,
                                 **({"batch_seeds": batch} if batch else {})),
    }
    atomic_write_json(out / SUMMARY, summary)
    checkpoint.unlink(missing_ok=True)  # the run is finished: nothing left to resume
    return summary


def train_batch(configs: list[TrainConfig], outs: list[str | Path], progress: bool = True,
                command: list[str] | str | None = None, commands: list | None = None) -> list[dict]:
    """Train (or resume) the runs ``configs[k]`` into ``outs[k]`` as seed batches (:mod:`igx_lite.lab.batched`),
    holding every folder's lock; each folder ends exactly as :func:`train_run` leaves it (``command``: the
    provenance's command of every run, or ``commands``: one per run). Runs resume from their own checkpoints;
    where those stand at different episodes (a kill between two seeds' saves), the runs behind train first, as a
    batch of their own, until they reach the next ones, which then join them. Returns the summaries, in order."""
    check_batch(configs)
    check_fits(configs[0], seeds=len(configs))
    outs = [Path(o) for o in outs]
    commands = {id(out): c for out, c in zip(outs, commands or [command] * len(configs))}
    for config, out in zip(configs, outs):
        check_run_folder(config, out, resume=(out / CHECKPOINT).exists() or (out / SUMMARY).exists())
    with contextlib.ExitStack() as locks:
        for out in outs:
            locks.enter_context(folder_lock(out, "run"))
        groups: dict[int, list[Trainer]] = {}
        folders: dict[int, Path] = {}
        for config, out in zip(configs, outs):
            remove_temporaries(out)
            if (out / SUMMARY).exists():
                (out / CHECKPOINT).unlink(missing_ok=True)
                continue
            checkpoint = out / CHECKPOINT
            trainer = trainer_for(config, checkpoint if checkpoint.exists() else None)
            groups.setdefault(trainer.episode, []).append(trainer)
            folders[id(trainer)] = out
        def save(t: Trainer) -> None:
            save_checkpoint(folders[id(t)] / CHECKPOINT, detached(t.state_dict()))
            write_metrics(folders[id(t)] / METRICS, t.metrics)

        if groups:
            trainers: list[Trainer] = []
            episodes = sorted(groups)
            resumed = {id(t): episode for episode in episodes for t in groups[episode]}
            for k, episode in enumerate(episodes):
                trainers += groups[episode]
                until = episodes[k + 1] if k + 1 < len(episodes) else None
                BatchTrainer(trainers).train(on_checkpoint=save, progress=progress, until=until)
            batch = BatchTrainer(trainers)
            for t, test in zip(trainers, batch.test()):
                out = folders[id(t)]
                finish_run(t, out, resumed[id(t)], commands[id(out)] or "igx_lite.lab.run_folder.train_batch",
                           test=test, batch=sorted(x.config.seed for x in trainers))
    return [json.loads((out / SUMMARY).read_text()) for out in outs]


def exploration_summary(trainer: Trainer) -> dict:
    """Where the run's stored transitions ended, by source, and how loud its curiosity was
    (igx_lite.diagnostics): the summary's ``exploration``."""
    names = trainer.game.agent_names
    return {**trainer.exploration.summary(names),
            "intrinsic_ratio": intrinsic_ratio(trainer.metrics, names),
            "intrinsic_ratio_last_fifth": intrinsic_ratio(trainer.metrics, names, last=0.2)}


def evaluate_settings(out: str | Path, command: list[str] | str | None = None) -> dict:
    """The finished run in ``out`` tested in every TEST_SETTINGS setting, on the config's test episodes;
    cached in ``out/tests.json`` (a setting already there is not recomputed)."""
    out = Path(out)
    path = out / TESTS
    record = read_json(path, dict, "delete it: it is computed again") if path.exists() else {"settings": {}}
    if not isinstance(record.get("settings"), dict):
        raise RunFolderError(f"{path} holds no settings: delete it: it is computed again")
    missing = [name for name in TEST_SETTINGS if name not in record["settings"]]
    if not missing:
        return record
    trainer = load_model(out)
    for name in missing:
        view_radius, actions = TEST_SETTINGS[name]
        record["settings"][name] = trainer.test(view_radius=view_radius, actions=actions)
    record["provenance"] = provenance(command or "igx_lite.lab.run_folder.evaluate_settings", threads=trainer.config.threads)
    atomic_write_json(path, record)
    return record


def load_model(out: str | Path) -> Trainer:
    """A trainer holding the trained policies (and curiosity modules) of the finished run in ``out``;
    no replay buffer, no archive (and, for runs whose model.pt keeps the policies alone, untrained critics)."""
    out = Path(out)
    config = TrainConfig.from_dict(read_summary(out)["config"])
    trainer = trainer_for(config)
    state = load_checkpoint(out / MODEL, config.to_dict(), normalise=TrainConfig.normalised)
    if "learner" in state:  # written before model.pt kept the policies alone: every MADDPG network
        trainer.learner.load_state_dict(state["learner"])
    elif "actors" in state:
        trainer.learner.actors.load_state_dict(state["actors"])
    else:
        raise CheckpointError(f"{out / MODEL} holds no policies ('actors'): retrain the run")
    if trainer.curiosity is not None:
        if "curiosity" not in state:
            raise CheckpointError(f"{out / MODEL} holds no curiosity module (written by an older version); retrain the run")
        trainer.curiosity.load_state_dict(state["curiosity"])
    return trainer
