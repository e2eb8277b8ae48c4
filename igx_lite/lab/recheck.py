"""Retrain finished runs from their own summaries and compare with what they hold
(``python -m igx_lite recheck RUN_FOLDER...``).

A run folder's ``summary.json`` holds the run's whole config, and runs are deterministic on the same
machine, so anyone can check a committed result: train it again from scratch, in a scratch folder, and
compare. What must be the same: every metric but the wall-time column, the test results, the exploration
summary, the step counts and, where the folder keeps one, every tensor and value of ``model.pt`` (its
bytes may differ where Python's pickle shares equal strings differently). What may differ: the
wall times and the provenance (the code may be at another commit: that is what is being checked).

Bit-identity holds on the same CPU and library build only: another CPU model rounds some sums in another
order, the last bits differ from the first update on, and a few hundred updates later the run is another
run. So the table first says whether each run was trained on a machine like this one (:func:`build`), and
for every run that differs, where it first departs (the first metrics row and field) and how far apart
its endpoint (catches per test episode) came out. Across machines, per-seed numbers are not reproducible;
an experiment's conclusions, as distributions over seeds, should be.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import torch

from igx_lite.lab.run_folder import MODEL, SUMMARY, RunFolderError, read_metrics, read_summary
from igx_lite.lab.sweep import RunSpec, run_all
from igx_lite.train_config import TrainConfig

SAME_KEYS = ("test", "exploration", "env_steps", "explore_steps", "updates")
"""The summary's entries a retrained run must reproduce exactly."""
WALL_TIME = "seconds"
"""The metrics column that is the wall clock, not a result."""
ENDPOINT = "contacts_per_episode"
"""The test result compared for size where a run differs: catches (contacts) per test episode."""


def build(provenance: dict) -> dict:
    """What of a run's provenance decides its last bits: the CPU model and the library versions (a run
    trained before the kit recorded torch's version has none)."""
    return {"cpu": provenance["machine"]["cpu"], "python": provenance.get("python"),
            "numpy": provenance.get("numpy"), "torch": provenance.get("torch")}


def same_build(a: dict, b: dict) -> bool:
    """Two builds (:func:`build`) that must give the same bits: every part both record is equal."""
    return all(a[k] == b[k] for k in a if a[k] is not None and b[k] is not None)


def first_difference(a: list[dict], b: list[dict]) -> dict | None:
    """The first metrics row (by episode) and field in which ``b`` departs from ``a``, or None."""
    for row_a, row_b in zip(a, b):
        for field in row_a:
            if not same_values(row_a[field], row_b.get(field)):
                return {"episode": row_a.get("episode"), "field": field, "committed": row_a[field],
                        "retrained": row_b.get(field)}
    if len(a) != len(b):
        return {"episode": None, "field": "rows", "committed": len(a), "retrained": len(b)}
    return None


def same_values(a, b) -> bool:
    """Equal, bit for bit: nested dicts and lists, tensors (dtype and shape too), numbers, with NaN equal to NaN
    (a metric of an interval without an update is NaN in both runs; Python's ``==`` calls two NaNs different)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_values(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_values(x, y) for x, y in zip(a, b))
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def stored_model(folder: Path) -> dict:
    """A run's ``model.pt``, its config with every field present: a run saved before a field existed holds the
    same config without it (its default), so only the weights and the values it uses are compared."""
    from igx_lite.train_config import TrainConfig

    model = torch.load(folder / MODEL, weights_only=True)
    return {**model, "config": TrainConfig.normalised(model["config"])}


def compare_runs(committed: Path, retrained: Path) -> dict:
    """What of ``retrained`` equals ``committed``: metrics (but wall time), the summary's results, the model."""
    a, b = read_summary(committed), read_summary(retrained)
    rows = [[{k: v for k, v in r.items() if k != WALL_TIME} for r in read_metrics(f)] for f in (committed, retrained)]
    kept = (committed / MODEL).exists()
    return {
        "run": str(committed),
        "trained_at": a["provenance"]["commit"],
        "retrained_at": b["provenance"]["commit"],
        "trained_on": build(a["provenance"]),
        "retrained_on": f"{b['provenance']['machine']['cpu']}, {b['provenance']['machine']['cores']} cores, "
                        f"{b['provenance']['date'][:10]}",
        "same_build": same_build(build(a["provenance"]), build(b["provenance"])),
        "first_difference": first_difference(*rows),
        "endpoint": [s["test"].get(ENDPOINT) for s in (a, b)],
        "metrics": first_difference(*rows) is None,
        "summary": all(same_values(a.get(k), b.get(k)) for k in SAME_KEYS),
        "model": same_values(*(stored_model(f) for f in (committed, retrained))) if kept else None,
    }


def reproduced(result: dict) -> bool:
    """True if a :func:`compare_runs` result is the same in every part the folder keeps."""
    return result["metrics"] and result["summary"] and result["model"] is not False


def recheck(folders: list[str | Path], scratch: str | Path | None = None, workers: int = 2, executor=None,
            progress: bool = True, batch_seeds: int | None = 1) -> list[dict]:
    """Retrain every finished run in ``folders`` into ``scratch`` (a new temporary folder by default) and
    compare each with its folder (:func:`compare_runs`); ``batch_seeds``: runs of one configuration retrain as seed
    batches (:func:`~igx_lite.lab.sweep.run_all`), which must give each run's files exactly."""
    folders = [Path(f) for f in folders]
    for folder in folders:
        if not (folder / SUMMARY).is_file():
            raise RunFolderError(f"{folder} holds no finished run (no {SUMMARY}): nothing to recheck")
    scratch = Path(scratch) if scratch is not None else Path(tempfile.mkdtemp(prefix="igx_recheck_"))
    specs = [RunSpec(TrainConfig.from_dict(read_summary(f)["config"]), scratch / f"{i:03d}_{f.name}",
                     command=f"python -m igx_lite recheck {f}") for i, f in enumerate(folders)]
    run_all(specs, workers=workers, executor=executor, progress=progress, batch_seeds=batch_seeds)
    return [compare_runs(f, s.out) for f, s in zip(folders, specs)]


def format_recheck(results: list[dict]) -> str:
    """One line per run: where it was trained, and whether each part came out the same."""
    word = {True: "same", False: "DIFFERENT", None: "not kept"}
    lines = []
    elsewhere = [r for r in results if not r["same_build"]]
    if elsewhere:
        builds = sorted({", ".join(f"{k} {v}" for k, v in r["trained_on"].items() if v) for r in elsewhere})
        lines += [f"note: {len(elsewhere)} of {len(results)} runs were trained on another machine or library build "
                  f"({'; '.join(builds)}) than this one ({results[0]['retrained_on']}).",
                  "      Runs are bit-identical only on the same CPU and build, so DIFFERENT is expected for them; "
                  "compare the experiment's distributions over seeds instead.", ""]
    lines.append(f"{'run':40s} {'trained at':14s} {'metrics':9s} {'results':9s} {'model.pt':9s}")
    for r in results:
        lines.append(f"{r['run']:40s} {r['trained_at'][:7] + ('+dirty' if r['trained_at'].endswith('+dirty') else ''):14s} "
                     f"{word[r['metrics']]:9s} {word[r['summary']]:9s} {word[r['model']]:9s}".rstrip()
                     + ("" if r["same_build"] else "  (another machine)"))
        if not reproduced(r):
            lines.append("    " + departure(r))
    bad = sum(not reproduced(r) for r in results)
    commits = sorted({r["retrained_at"] for r in results})
    machines = sorted({r["retrained_on"] for r in results})
    lines.append(f"{len(results) - bad} of {len(results)} runs reproduced exactly, retrained at {', '.join(commits)} "
                 f"on {'; '.join(machines)}")
    return "\n".join(lines)


def departure(result: dict) -> str:
    """Where a run that differs first departs, and how far apart its endpoint came out."""
    first = result["first_difference"]
    where = ("metrics the same" if first is None else
             f"first departs at episode {first['episode']:.0f}, {first['field']}: {first['committed']} against "
             f"{first['retrained']}" if first["field"] != "rows" else
             f"metrics hold {first['committed']} rows against {first['retrained']}")
    committed, retrained = result["endpoint"]
    if committed is None or retrained is None:
        return where
    return f"{where}; {ENDPOINT}: {committed:g} committed, {retrained:g} retrained ({retrained - committed:+.4g})"
