"""Provenance: where a result came from (the command, the commit, the machine, the date, the versions),
written beside every result (``summary.json``, ``results.json``)."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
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


def provenance(command: list[str] | str, **extra: Any) -> dict[str, Any]:
    """Where a result came from: command, commit, machine, date, versions."""
    import numpy
    import torch

    if not isinstance(command, str):
        command = " ".join(command)
    info = {
        "command": command,
        "commit": git_commit(),
        "machine": {"host": platform.node(), "cpu": cpu_model(), "cores": os.cpu_count(), "system": platform.platform()},
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "torch": torch.__version__,
    }
    info.update(extra)
    return info
