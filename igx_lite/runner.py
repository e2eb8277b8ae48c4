"""Running many training runs: one process per run, resumable run by run.

A run is a (config, folder) pair. Finished runs (``summary.json`` present) are
skipped; unfinished ones (a checkpoint) resume where they stopped; the rest
start. Runs go to a pool of worker processes (torch limited to one thread each:
on 2 cores that was faster than threads). The executor is a parameter, so that
runs can later be spread over machines.
"""

from __future__ import annotations

import json
import multiprocessing
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from igx_lite.runs import CHECKPOINT, SUMMARY, RunFolderError, train_run
from igx_lite.train import TrainConfig


@dataclass(frozen=True)
class RunSpec:
    config: TrainConfig
    out: Path
    command: str = ""

    @property
    def finished(self) -> bool:
        """True if the folder holds this run, finished; an error if it holds another run."""
        path = self.out / SUMMARY
        if not path.exists():
            return False
        if TrainConfig.normalised(json.loads(path.read_text())["config"]) != self.config.to_dict():
            raise RunFolderError(f"{self.out} holds a finished run of another configuration; move it away or choose another folder")
        return True


def _run_one(spec: RunSpec) -> dict:
    resume = (spec.out / CHECKPOINT).exists()
    return train_run(spec.config, spec.out, resume=resume, progress=False, command=spec.command)


def run_all(specs: list[RunSpec], workers: int = 2, executor: Executor | None = None, progress: bool = True) -> list[dict]:
    """Run every unfinished spec; returns the summaries of all specs, in order."""
    todo = [s for s in specs if not s.finished]
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc="runs", unit="run", disable=not progress)
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {executor.submit(_run_one, s): s for s in todo}
        for future in as_completed(futures):
            future.result()  # a failed run stops the sweep with its error; finished runs stay
            bar.update(1)
            left = sum(not f.done() for f in futures)
            bar.set_postfix(running=min(left, workers), waiting=max(left - workers, 0), refresh=False)
    finally:
        bar.close()
        if own:
            executor.shutdown(cancel_futures=True)
    return [json.loads((s.out / SUMMARY).read_text()) for s in specs]
