"""Provenance: where a result came from (the command, the commit, the machine, the date, the versions),
written beside every result (``summary.json``, ``results.json``).

A command is kept as a reader would type it at the repository's root (``python -m igx_lite ...``, paths
relative to the repository, the home folder as ``~``), and a machine by its CPU, cores and system: no host
name, no absolute path of the machine that wrote it. A table built from runs carries the provenance of the
runs (:func:`runs_provenance`), not of the machine that rebuilt it."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from igx_lite.lab.files import PACKAGE


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def machine() -> str:
    """CPU model and core count, e.g. for a table caption."""
    return f"{cpu_model()}, {os.cpu_count()} cores"


COMMIT_VARIABLE = "IGX_COMMIT"
"""The commit of code that runs away from its checkout (a Ray worker): the driver sets it (igx_lite.lab.cluster)."""


def git_commit() -> str:
    """The commit the kit's code is at, with ``+dirty`` if it has uncommitted changes."""
    if os.environ.get(COMMIT_VARIABLE):
        return os.environ[COMMIT_VARIABLE]
    root = PACKAGE.parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "igx_lite"], cwd=root, capture_output=True, text=True)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def typed_path(word: str) -> str:
    """A path as a reader types it: relative to the repository when inside it, ``~/...`` inside the home
    folder, else as it is. Words that are not absolute paths are returned unchanged."""
    if not word.startswith("/"):
        return word
    path, root, home = Path(word), PACKAGE.parent.resolve(), Path.home()
    for base, prefix in ((root, ""), (home, "~/")):
        try:
            rest = path.resolve().relative_to(base.resolve())
        except (ValueError, OSError):
            continue
        return prefix + str(rest) if str(rest) != "." else (prefix.rstrip("/") or ".")
    return word


def typed_command(command: list[str] | str) -> str:
    """``command`` as typed at the repository's root: ``sys.argv`` of ``python -m igx_lite`` begins with
    the absolute path of ``igx_lite/__main__.py``, written back as ``python -m igx_lite``; ``--opt=/abs/path``
    and plain absolute paths become relative (:func:`typed_path`)."""
    words = command.split() if isinstance(command, str) else [str(w) for w in command]
    if words and words[0].endswith(("igx_lite/__main__.py", "igx_lite/__main__")):
        words = ["python", "-m", "igx_lite", *words[1:]]
    typed = []
    for word in words:
        option, eq, value = word.partition("=")
        typed.append(f"{option}={typed_path(value)}" if eq and option.startswith("--") else typed_path(word))
    return " ".join(typed)


def runs_provenance(summaries: list[dict]) -> dict[str, Any]:
    """The provenance of a table built from runs: who trained them and where, in provenance's own shape
    (every distinct command, commit, CPU and system, joined with '; '; the date of the latest run). The same
    runs give the same record on any machine that rebuilds the table."""
    provs = [s["provenance"] for s in summaries]
    if not provs:
        return {}

    def joined(values):  # one value as it is; several, sorted and joined
        distinct = {v for v in values}
        return next(iter(distinct)) if len(distinct) == 1 else "; ".join(sorted(str(v) for v in distinct))

    return {"command": joined(typed_command(p["command"]) for p in provs),
            "commit": joined(p["commit"] for p in provs),
            "machine": {"cpu": joined(p["machine"]["cpu"] for p in provs),
                        "cores": joined(p["machine"]["cores"] for p in provs),
                        "system": joined(p["machine"].get("system", "") for p in provs)},
            "date": max(p["date"] for p in provs), "first_date": min(p["date"] for p in provs), "runs": len(provs),
            **{k: joined(p[k] for p in provs) for k in ("python", "numpy", "torch") if all(k in p for p in provs)}}


def commits_text(commit: str) -> str:
    """A provenance's commit (or commits, joined with '; ') for a sentence: 'commit abc1234', 'commits
    abc1234, def5678' ('+dirty' kept), or, for more than three, how many (each run's summary.json names its own)."""
    commits = [c.strip() for c in commit.split(";")]
    if len(commits) > 3:
        return f"{len(commits)} commits (each run's summary.json names its own)"
    shown = ", ".join(c[:7] + ("+dirty" if c.endswith("+dirty") else "") for c in commits)
    return f"commit{'s' * (len(commits) > 1)} {shown}"


def provenance(command: list[str] | str, **extra: Any) -> dict[str, Any]:
    """Where a result came from: command (as typed, :func:`typed_command`), commit, machine, date, versions."""
    import numpy
    import torch

    info = {
        "command": typed_command(command),
        "commit": git_commit(),
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "system": platform.platform()},
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "torch": torch.__version__,
    }
    info.update(extra)
    return info
