"""Retrain finished runs from their own summaries and compare with what they hold
(``python -m igx_lite recheck RUN_FOLDER...``).

A run folder's ``summary.json`` holds the run's whole config, and runs are deterministic on the same
machine, so anyone can check a committed result: train it again from scratch, in a scratch folder, and
compare. What must be the same: every metric but the wall-time column, the test results, the exploration
summary, the step counts and, where the folder keeps one, every tensor and value of ``model.pt`` (its
bytes may differ where Python's pickle shares equal strings differently). What may differ: the
wall times and the provenance (the code may be at another commit: that is what is being checked).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import torch

from igx_lite.runner import RunSpec, run_all
from igx_lite.runs import MODEL, SUMMARY, RunFolderError, read_metrics, read_summary
from igx_lite.train_config import TrainConfig

SAME_KEYS = ("test", "exploration", "env_steps", "explore_steps", "updates")
"""The summary's entries a retrained run must reproduce exactly."""
WALL_TIME = "seconds"
"""The metrics column that is the wall clock, not a result."""


def same_values(a, b) -> bool:
    """Two loaded checkpoints hold the same keys, values and tensors (bit for bit, dtype and shape)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_values(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_values(x, y) for x, y in zip(a, b))
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)
    return type(a) is type(b) and a == b


def compare_runs(committed: Path, retrained: Path) -> dict:
    """What of ``retrained`` equals ``committed``: metrics (but wall time), the summary's results, the model."""
    a, b = read_summary(committed), read_summary(retrained)
    rows = [[{k: v for k, v in r.items() if k != WALL_TIME} for r in read_metrics(f)] for f in (committed, retrained)]
    kept = (committed / MODEL).exists()
    return {
        "run": str(committed),
        "trained_at": a["provenance"]["commit"],
        "retrained_at": b["provenance"]["commit"],
        "retrained_on": f"{b['provenance']['machine']['cpu']}, {b['provenance']['machine']['cores']} cores, "
                        f"{b['provenance']['date'][:10]}",
        "metrics": rows[0] == rows[1],
        "summary": all(a.get(k) == b.get(k) for k in SAME_KEYS),
        "model": same_values(*(torch.load(f / MODEL, weights_only=True) for f in (committed, retrained))) if kept else None,
    }


def reproduced(result: dict) -> bool:
    """True if a :func:`compare_runs` result is the same in every part the folder keeps."""
    return result["metrics"] and result["summary"] and result["model"] is not False


def recheck(folders: list[str | Path], scratch: str | Path | None = None, workers: int = 2, executor=None,
            progress: bool = True) -> list[dict]:
    """Retrain every finished run in ``folders`` into ``scratch`` (a new temporary folder by default) and
    compare each with its folder (:func:`compare_runs`)."""
    folders = [Path(f) for f in folders]
    for folder in folders:
        if not (folder / SUMMARY).is_file():
            raise RunFolderError(f"{folder} holds no finished run (no {SUMMARY}): nothing to recheck")
    scratch = Path(scratch) if scratch is not None else Path(tempfile.mkdtemp(prefix="igx_recheck_"))
    specs = [RunSpec(TrainConfig.from_dict(read_summary(f)["config"]), scratch / f"{i:03d}_{f.name}",
                     command=f"python -m igx_lite recheck {f}") for i, f in enumerate(folders)]
    run_all(specs, workers=workers, executor=executor, progress=progress)
    return [compare_runs(f, s.out) for f, s in zip(folders, specs)]


def format_recheck(results: list[dict]) -> str:
    """One line per run: where it was trained, and whether each part came out the same."""
    word = {True: "same", False: "DIFFERENT", None: "not kept"}
    lines = [f"{'run':40s} {'trained at':14s} {'metrics':9s} {'results':9s} {'model.pt':9s}"]
    for r in results:
        lines.append(f"{r['run']:40s} {r['trained_at'][:7] + ('+dirty' if r['trained_at'].endswith('+dirty') else ''):14s} "
                     f"{word[r['metrics']]:9s} {word[r['summary']]:9s} {word[r['model']]:9s}".rstrip())
    bad = sum(not reproduced(r) for r in results)
    commits = sorted({r["retrained_at"] for r in results})
    machines = sorted({r["retrained_on"] for r in results})
    lines.append(f"{len(results) - bad} of {len(results)} runs reproduced exactly, retrained at {', '.join(commits)} "
                 f"on {'; '.join(machines)}")
    return "\n".join(lines)
