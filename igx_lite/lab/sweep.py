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
from igx_lite.lab.run_folder import CHECKPOINT, SUMMARY, check_same_run, read_summary, train_run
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


def run_all(specs: list[RunSpec], workers: int = 2, executor: Executor | None = None, progress: bool = True) -> list[dict]:
    """Run every unfinished spec; returns the summaries of all specs, in order."""
    todo = [s for s in specs if not s.finished]
    bar = tqdm(total=len(specs), initial=len(specs) - len(todo), desc="runs", unit="run", disable=not progress)
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                       initializer=die_with_parent, initargs=(os.getpid(),))
    elsewhere = not getattr(executor, "shares_files", True)  # its workers see none of this disk
    try:
        if elsewhere:  # the executor writes each run's files here as they come back
            futures = [executor.submit_run(s) for s in todo]
        else:
            futures = [executor.submit(_run_one, s) for s in todo]
        for future in as_completed(futures):
            future.result()  # a failed run stops the sweep with its error; finished runs stay
            bar.update(1)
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
