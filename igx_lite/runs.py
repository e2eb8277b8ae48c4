"""A run folder: what ``python -m igx_lite train ... --out DIR`` writes.

    DIR/metrics.csv      one row per evaluation (returns, losses, wall time)
    DIR/checkpoint.pt    everything needed to resume (written atomically)
    DIR/model.pt         the trained policies (and curiosity modules) alone, no optimiser state
    DIR/summary.json     written last: method, seed, episodes, steps, train_seconds,
                         test returns, exploration diagnostics, the config, provenance
    DIR/tests.json       the trained policies tested in other settings (TEST_SETTINGS),
                         written on demand by :func:`evaluate_settings` (``reproduce`` does)

A folder with ``summary.json`` holds a finished run; one with only a checkpoint,
an unfinished run that ``resume=True`` continues exactly.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from igx_lite.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from igx_lite.diagnostics import intrinsic_ratio
from igx_lite.files import atomic_write_bytes, atomic_write_json, provenance
from igx_lite.train import Trainer, TrainConfig

CHECKPOINT, METRICS, SUMMARY, MODEL, TESTS = "checkpoint.pt", "metrics.csv", "summary.json", "model.pt", "tests.json"
TEST_SETTINGS = {
    "train_view_greedy": ("train", "greedy"),
    "full_view_sampled": (None, "sampled"),
    "full_view_greedy": (None, "greedy"),
}
"""Name -> (view radius, actions) of the test settings every run is tabled under: the training
observations with greedy actions (the kit's test), and full observability (the view radius removed),
sampled or greedy: the reading of the paper's "different setting from the training" that matches
the order of magnitude of its prey column (notebook 04, interpretation 2)."""


class RunFolderError(RuntimeError):
    """The output folder holds something that this run must not overwrite."""


def write_metrics(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(path, text.getvalue().encode())


def train_run(config: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True,
              command: list[str] | str | None = None) -> dict:
    """Train (or resume) one run into ``out``; returns the summary."""
    out = Path(out)
    checkpoint = out / CHECKPOINT
    if (out / SUMMARY).exists():
        if not resume:
            raise RunFolderError(f"{out} already holds a finished run ({SUMMARY}); choose another --out")
        return json.loads((out / SUMMARY).read_text())  # finished: nothing to resume, nothing to rewrite
    if resume and not checkpoint.exists():
        raise RunFolderError(f"nothing to resume in {out}: it holds no {CHECKPOINT}")
    if checkpoint.exists() and not resume:
        raise RunFolderError(f"{out} holds an unfinished run ({CHECKPOINT}); pass --resume to continue it")
    out.mkdir(parents=True, exist_ok=True)
    trainer = Trainer.resume(config, checkpoint) if resume and checkpoint.exists() else Trainer(config)
    resumed_at = trainer.episode

    def save(t: Trainer) -> None:
        t.save(checkpoint)
        write_metrics(out / METRICS, t.metrics)

    trainer.train(on_checkpoint=save, progress=progress)
    write_metrics(out / METRICS, trainer.metrics)  # also when a kill fell between checkpoint and metrics
    # The policies (and curiosity modules) alone: no critics, targets or optimiser state.
    model = {"config": config.to_dict(), "actors": trainer.learner.actors.state_dict()}
    if trainer.curiosity is not None:
        model["curiosity"] = trainer.curiosity.state_dict(optimiser=False)
    save_checkpoint(out / MODEL, model)
    summary = {
        "method": config.method,
        "seed": config.seed,
        "episodes": config.episodes,
        "steps": config.game.max_steps,
        "train_seconds": round(trainer.train_seconds, 3),
        "env_steps": trainer.env_steps,
        "explore_steps": trainer.explore_steps,
        "updates": trainer.updates,
        "test": trainer.test(),
        "exploration": exploration_summary(trainer),
        "resumed_at_episode": resumed_at or None,
        "config": config.to_dict(),
        "provenance": provenance(command or "igx_lite.runs.train_run", threads=config.threads),
    }
    atomic_write_json(out / SUMMARY, summary)
    return summary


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
    record = json.loads(path.read_text()) if path.exists() else {"settings": {}}
    missing = [name for name in TEST_SETTINGS if name not in record["settings"]]
    if not missing:
        return record
    trainer = load_model(out)
    for name in missing:
        view_radius, actions = TEST_SETTINGS[name]
        record["settings"][name] = trainer.test(view_radius=view_radius, actions=actions)
    record["provenance"] = provenance(command or "igx_lite.runs.evaluate_settings", threads=trainer.config.threads)
    atomic_write_json(path, record)
    return record


def load_model(out: str | Path) -> Trainer:
    """A trainer holding the trained policies (and curiosity modules) of the finished run in ``out``;
    no replay buffer, no archive (and, for runs whose model.pt keeps the policies alone, untrained critics)."""
    out = Path(out)
    config = TrainConfig.from_dict(json.loads((out / SUMMARY).read_text())["config"])
    trainer = Trainer(config)
    state = load_checkpoint(out / MODEL, config.to_dict(), normalise=TrainConfig.normalised)
    if "learner" in state:  # written before model.pt kept the policies alone: every MADDPG network
        trainer.learner.load_state_dict(state["learner"])
    else:
        trainer.learner.actors.load_state_dict(state["actors"])
    if trainer.curiosity is not None:
        if "curiosity" not in state:
            raise CheckpointError(f"{out / MODEL} holds no curiosity module (written by an older version); retrain the run")
        trainer.curiosity.load_state_dict(state["curiosity"])
    return trainer
