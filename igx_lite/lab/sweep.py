"""Running many training runs: one process per run, resumable run by run.

A run is a (config, folder) pair. Finished runs (``summary.json`` present) are
skipped; unfinished ones (a checkpoint) resume where they stopped; the rest
start. Runs go to a pool of worker processes (torch limited to one thread each:
on 2 cores that was faster than threads). The executor is a parameter: an executor
whose workers do not share this disk (``shares_files = False``: a Ray cluster,
:mod:`igx_lite.lab.cluster`) takes each run whole (``submit_run``) and writes the files
that come back into the run's folder here. Pool workers end with the process that started them
(:func:`die_with_parent`): a killed sweep leaves no process behind.
"""

from __future__ import annotations

import ctypes
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from igx_lite.lab.files import read_json
from igx_lite.lab.run_folder import CHECKPOINT, SUMMARY, check_same_run, read_summary, train_batch, train_run
from igx_lite.train_config import TrainConfig

PR_SET_PDEATHSIG = 1
"""Linux prctl option: the signal a process gets when its parent ends."""
PARENT_POLL_SECONDS = 1.0
"""How often a worker checks that its parent is alive, where prctl is not available."""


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
        check_same_run(self.config, self.out, read_summary(self.out)["config"])
        return True


def die_with_parent(parent: int) -> None:
    """Make this (worker) process end when process ``parent`` ends, killed or not.

    Linux delivers SIGTERM at once (prctl PR_SET_PDEATHSIG); everywhere, a daemon thread also
    checks every PARENT_POLL_SECONDS whether the process was handed to another parent.
    """
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # it ended before the line above
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_SECONDS)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, daemon=True, name="die-with-parent").start()


def _stop_workers(executor: ProcessPoolExecutor) -> None:
    """End the pool's workers now, their runs too (checkpoints are atomic: a later call resumes them)."""
    processes = getattr(executor, "_processes", None) or {}  # pid -> Process (the pool's own table)
    for process in list(processes.values()):
        process.terminate()


def _run_one(spec: RunSpec) -> dict:
    resume = (spec.out / CHECKPOINT).exists()
    return train_run(spec.config, spec.out, resume=resume, progress=False, command=spec.command)


def _run_batch(specs: list[RunSpec]) -> list[dict]:
    return train_batch([s.config for s in specs], [s.out for s in specs], progress=False,
                       commands=[s.command for s in specs])


def batches(specs: list[RunSpec], seeds: int) -> list[list[RunSpec]]:
    """The specs in batches of at most ``seeds`` runs of one configuration, seeds apart (a seed twice goes to
    two batches), in the order their first runs come."""
    groups: dict = {}
    for spec in specs:
        key = json.dumps({**spec.config.to_dict(), "seed": None}, sort_keys=True)
        groups.setdefault(key, []).append(spec)
    out = []
    for group in groups.values():
        while group:
            batch, rest, taken = [], [], set()
            for spec in group:
                if len(batch) < seeds and spec.config.seed not in taken:
                    batch.append(spec)
                    taken.add(spec.config.seed)
                else:
                    rest.append(spec)
            out.append(batch)
            group = rest
    return sorted(out, key=lambda b: specs.index(b[0]))


def run_all(specs: list[RunSpec], workers: int = 2, executor: Executor | None = None, progress: bool = True,
            batch_seeds: int | None = 1) -> list[dict]:
    """Run every unfinished spec; returns the summaries of all specs, in order. ``batch_seeds``: runs of one
    configuration train as seed batches of this many (:mod:`igx_lite.lab.batched`; 1: one run per process,
    None: chosen from the runs, the workers and the memory). An executor elsewhere with ``submit_batch`` (Ray)
    takes one batch per task."""
    todo = [s for s in specs if not s.finished]
    if batch_seeds is not None and batch_seeds < 1:
        raise ValueError(f"batch_seeds = {batch_seeds!r} is not allowed: expected an integer >= 1")
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc="runs", unit="run", disable=not progress)
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=die_with_parent, initargs=(os.getpid(),))
    elsewhere = not getattr(executor, "shares_files", True)  # its workers see none of this disk
    try:
        seeds = 1
        if batch_seeds != 1 and todo:
            from igx_lite.lab.memory import batch_seeds_for

            seeds = batch_seeds or batch_seeds_for(todo[0].config, len(todo), getattr(executor, "cpus", workers))
        if elsewhere and seeds > 1 and hasattr(executor, "submit_batch"):  # one task per batch
            futures = [executor.submit_batch(b) for b in batches(todo, seeds)]
        elif elsewhere:  # the executor writes each run's files here as they come back
            futures = [executor.submit_run(s) for s in todo]
        elif seeds == 1:
            futures = [executor.submit(_run_one, s) for s in todo]
        else:
            futures = [executor.submit(_run_batch, b) for b in batches(todo, seeds)]
        for future in as_completed(futures):
            result = future.result()  # a failed run stops the sweep with its error; finished runs stay
            bar.update(len(result) if isinstance(result, list) else 1)
            left = sum(not f.done() for f in futures)
            bar.set_postfix(running=min(left, workers), waiting=max(left - workers, 0), refresh=False)
    except BaseException:
        if own:  # an error or an interrupt: the other runs stop too, rather than finish unwatched
            _stop_workers(executor)
        raise
    finally:
        bar.close()
        if own:
            executor.shutdown(cancel_futures=True)
    return [read_json(s.out / SUMMARY) for s in specs]
