"""What each notebook costs to run: wall time and the kernel's peak memory in each of its budgets
(:mod:`igx_lite.course.budgets`): smoke (``IGX_SMOKE=1``, as the tests run it), class (``IGX_BUDGET=class``, sized for
a lab) and full (as committed), measured by executing it with nbconvert on this machine (``python -m igx_lite bench
notebooks``), with the machine's load average beside each figure (the machine may be shared). docs/course.md's
table of lab times is computed from the record (:mod:`igx_lite.course.schedule`, by ``make readme``), and every
notebook prints its own line of it at its top (:func:`cost_summary`).

The kernel's memory is its resident set, sampled every ``SAMPLE_SECONDS`` while the notebook runs (the
kernel and any process it starts, summed): a peak between two samples can be missed, so the figure is a
lower bound, close to the truth for the notebooks' long-lived arrays and networks."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

from igx_lite.lab.files import read_json, shown, write_record
from igx_lite.lab.provenance import provenance

MODES = {"smoke": {"IGX_SMOKE": "1"}, "class": {"IGX_BUDGET": "class"}, "full": {}}
"""Each mode's environment beside the user's (``IGX_SMOKE`` and ``IGX_BUDGET`` removed first: full is the default)."""
SAMPLE_SECONDS = 0.2
RECORD = Path("data") / "course" / "costs.json"
"""Where the measurement is kept, relative to the repository."""


def tree_rss(process: psutil.Process) -> int:
    """Resident bytes of ``process`` and every process below it (0 for those that ended meanwhile)."""
    total = 0
    for p in [process, *process.children(recursive=True)]:
        try:
            total += p.memory_info().rss
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return total


def run_notebook(notebook: Path, mode: str, timeout: int = 1800, keep: Path | None = None) -> dict:
    """Execute ``notebook`` top to bottom in ``mode`` (into a scratch copy: the committed file is not touched; with
    ``keep``, the executed copy is kept there as ``<name>.<mode>.ipynb``, to read what that budget's runs showed);
    returns its wall seconds, the kernel's peak resident memory in MB and the machine's mean 1-minute load average
    while it ran (this notebook included: about 1 on an otherwise idle machine). Raises if a cell fails."""
    env = {k: v for k, v in os.environ.items() if k not in ("IGX_SMOKE", "IGX_BUDGET", "MPLBACKEND")}
    env.update(MODES[mode])
    with tempfile.TemporaryDirectory(prefix="igx_costs_") as scratch:
        env.setdefault("IGX_RUNS", str(Path(scratch) / "runs"))
        out_dir, out_name = (keep.resolve(), f"{notebook.stem}.{mode}.ipynb") if keep else (Path(scratch), notebook.name)
        out_dir.mkdir(parents=True, exist_ok=True)
        command = [sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute",
                   f"--ExecutePreprocessor.timeout={timeout}", "--output-dir", str(out_dir), "--output", out_name,
                   str(notebook.resolve())]
        start, peak, loads = time.perf_counter(), 0, []
        proc = subprocess.Popen(command, cwd=notebook.resolve().parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        parent = psutil.Process(proc.pid)
        while proc.poll() is None:
            kernels = [c for c in parent.children(recursive=True) if "ipykernel" in " ".join(_cmdline(c))]
            peak = max([peak, *(tree_rss(k) for k in kernels)])
            loads.append(os.getloadavg()[0])
            time.sleep(SAMPLE_SECONDS)
        out, err = proc.communicate()
        seconds = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{notebook.name} failed in {mode} mode:\n{err[-3000:]}")
    return {"seconds": round(seconds, 1), "peak_kernel_mb": round(peak / 2**20),
            "load": round(sum(loads) / max(len(loads), 1), 1)}


def _cmdline(process: psutil.Process) -> list[str]:
    try:
        return process.cmdline()
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return []


def measure(notebooks: list[Path], modes=tuple(MODES), out: Path | None = None, progress: bool = True,
            merge: bool = False, keep: Path | None = None) -> dict:
    """Run every notebook in every mode; write the record to ``out`` (default: the repository's ``RECORD``). With
    ``merge``, the notebooks measured replace their own entries in the record already there, which must come from
    this same kind of machine; each entry keeps the commit and date it was measured at. With ``keep``, every executed
    notebook is kept in that folder (:func:`run_notebook`)."""
    from tqdm.auto import tqdm

    from igx_lite.lab.files import repository_root

    unknown = [m for m in modes if m not in MODES]
    if unknown:
        raise ValueError(f"unknown mode(s) {unknown}: expected some of {list(MODES)}")
    path = out or repository_root() / RECORD
    command = ["python", "-m", "igx_lite", "bench", "notebooks", "--modes", *modes]
    if merge:
        command += ["--only", *(nb.stem for nb in notebooks)]
    prov = provenance(command)
    costs: dict = {}
    if merge and path.exists():
        old = read_json(path, dict, "delete it and measure every notebook again")
        if old["provenance"]["machine"]["cpu"] != prov["machine"]["cpu"]:
            raise ValueError(f"{shown(path)} was measured on {old['provenance']['machine']['cpu']}, this machine is "
                             f"{prov['machine']['cpu']}: measure every notebook here instead (no --only)")
        costs = old["costs"]
        for entry in costs.values():  # entries of a whole measurement: its commit and date
            entry.setdefault("measured", {"commit": old["provenance"]["commit"], "date": old["provenance"]["date"]})
    jobs = [(nb, mode) for nb in notebooks for mode in modes]
    for notebook, mode in tqdm(jobs, desc="notebooks", unit="run", disable=not progress):
        entry = costs.setdefault(notebook.name, {})
        entry[mode] = run_notebook(notebook, mode, keep=keep)
        entry["measured"] = {"commit": prov["commit"], "date": prov["date"]}
    costs = {name: costs[name] for name in sorted(costs)}
    record = {"what": "each notebook executed top to bottom with nbconvert, one at a time: wall seconds (the kernel's "
                      "start included) and the kernel's peak resident memory",
              "costs": costs, "provenance": prov}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_record(path, record)
    print(format_costs(record))
    print(f"wrote {shown(path)}")
    return record


def format_costs(record: dict) -> str:
    """The record as a Markdown table: a row per notebook, wall time and peak memory in each mode."""
    modes = [m for m in MODES if any(m in c for c in record["costs"].values())]
    head = "| notebook | " + " | ".join(f"{m}: time | {m}: peak memory" for m in modes) + " |"
    lines = [head, "|" + "---|" * (1 + 2 * len(modes))]
    for name, cost in record["costs"].items():
        cells = []
        for m in modes:
            c = cost.get(m)
            cells += [minutes(c["seconds"]), f"{c['peak_kernel_mb']} MB"] if c else ["", ""]
        lines.append(f"| {name.removesuffix('.ipynb')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def minutes(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.1f} min"


def cost_summary(notebook: str, record: dict | None = None) -> str:
    """What running ``notebook`` (a file name, e.g. "01_maddpg.ipynb") costs in each budget, from ``record``
    (default: the repository's ``RECORD``), with the machine, the load and the commit it was measured at: the
    lines each notebook prints at its top."""
    if record is None:
        from igx_lite.lab.files import repository_root

        record = read_json(repository_root() / RECORD, dict, "measure it again with `python -m igx_lite bench notebooks`")
    machine = record["provenance"]["machine"]
    entry = record["costs"].get(notebook, {})
    measured = entry.get("measured", record["provenance"])
    lines = [f"What this notebook costs to run, top to bottom, on {machine['cpu']} ({machine['cores']} cores), measured "
             f"by `python -m igx_lite bench notebooks` at commit {measured['commit'][:7]} on {measured['date'][:10]}:"]
    for mode in MODES:
        c = entry.get(mode)
        if c is None:
            lines.append(f"  {mode:5s}  not measured")
            continue
        load = f", load average {c['load']} on the {machine['cores']} cores meanwhile" if "load" in c else ""
        lines.append(f"  {mode:5s}  {minutes(c['seconds']):>7s}, kernel peak memory {c['peak_kernel_mb']} MB{load}")
    return "\n".join(lines)
