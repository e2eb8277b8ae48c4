"""File plumbing: atomic writes, checked reads and provenance, so nothing half-written looks complete.

Every problem with a file or folder is a :class:`FileError` whose message names the file, says
what is wrong with it and what to do; the command line prints it as one line.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
import tempfile
from pathlib import Path
from collections.abc import Callable
from typing import Any

TEMPORARY_SUFFIX = ".tmp"
"""Temporary files are ``.<name>.<random>.tmp`` beside their final name (:func:`atomic_write_bytes`)."""


class FileError(RuntimeError):
    """A file or folder that cannot be read or written as it is; the message says which and what to do."""


class WriteError(FileError):
    """A write that failed (disk full, file too large, no permission); the previous file is kept."""


_UMASK = os.umask(0)
os.umask(_UMASK)  # reading the umask means setting it; put it back at once


def atomic_write_bytes(path: str | Path, data: bytes, check: Callable[[Path], None] | None = None) -> Path:
    """Write ``data`` to ``path`` via a temporary file in the same folder and ``os.replace``.

    A crash leaves either the old file or the new one, never a partial one. ``check(tmp)``, if given, reads
    the written temporary file back before it takes the name; whatever it raises stops the write.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX)
    except OSError as err:
        raise WriteError(f"cannot write {path}: {err.strerror or err}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if os.path.getsize(tmp) != len(data):  # checked before it takes the final name
            raise OSError(f"{os.path.getsize(tmp)} of {len(data)} bytes written")
        if check is not None:
            check(Path(tmp))
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes files private; results are for everyone
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise WriteError(f"writing {path} failed ({err.strerror or err}); "
                         f"{'the previous file is kept' if path.exists() else 'nothing was written'}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def read_json(path: str | Path, kind: type = dict, remedy: str = "delete it, or choose another folder") -> Any:
    """The JSON value in ``path``, checked to be a ``kind``; a :class:`FileError` saying ``remedy`` if not."""
    path = Path(path)
    try:
        value = json.loads(path.read_bytes().decode("utf-8"))
    except OSError as err:
        raise FileError(f"cannot read {path}: {err.strerror or err}") from None
    except (UnicodeDecodeError, ValueError) as err:  # JSONDecodeError is a ValueError
        raise FileError(f"{path} is not a readable JSON file ({err}): {remedy}") from None
    if not isinstance(value, kind):
        raise FileError(f"{path} holds a JSON {type(value).__name__}, expected a {kind.__name__}: {remedy}")
    return value


def check_output_folder(path: str | Path, option: str = "--out") -> None:
    """Check that ``path`` is, or can become, a folder this process can write into, before any work.

    A :class:`FileError` names ``option`` and the obstacle: a file in the way, or a folder without
    write permission (tried with a temporary file, which also catches read-only file systems).
    """
    path = Path(path)
    existing = path
    while not existing.exists() and existing != existing.parent:
        if existing.is_symlink():
            raise FileError(f"{option} {path}: {existing} is a broken link; remove it or choose another folder")
        existing = existing.parent
    if not existing.is_dir():
        where = "is a file" if existing == path else f"lies under {existing}, which is a file"
        raise FileError(f"{option} {path} {where}; expected a folder: choose another {option}")
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as err:
        raise FileError(f"{option} {path}: cannot write into {existing} ({err.strerror or err}); "
                        f"choose another {option} or fix its permissions") from None


def remove_temporaries(folder: str | Path) -> list[Path]:
    """Delete the temporary files that writes into ``folder`` left when a process was killed mid-write.

    Call it only while holding the folder's lock (``igx_lite.locks``): then no write is in flight.
    """
    folder = Path(folder)
    stale = [p for p in folder.glob(f".*{TEMPORARY_SUFFIX}") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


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
"""The commit of code that runs away from its checkout (a Ray worker): the driver sets it (igx_lite.cluster)."""


def git_commit() -> str:
    """The commit the kit's code is at, with ``+dirty`` if it has uncommitted changes."""
    if os.environ.get(COMMIT_VARIABLE):
        return os.environ[COMMIT_VARIABLE]
    root = Path(__file__).resolve().parent.parent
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


ROOT_VARIABLE = "IGX_ROOT"
"""An environment variable naming the repository, for notebooks run from outside it."""


def repository_root() -> Path:
    """The repository that holds ``data/`` and ``notebooks/``: ``$IGX_ROOT`` if set; else the first folder
    at or above the working directory with a ``pyproject.toml`` and ``igx_lite/``; else the folder above
    the imported package (an editable install, as ``make venv`` makes). One clear error if none is found."""
    named = os.environ.get(ROOT_VARIABLE)
    if named:
        root = Path(named).expanduser().resolve()
        if not (root / "igx_lite").is_dir():
            raise FileNotFoundError(f"{ROOT_VARIABLE}={named!r} is not the igx_lite repository (it has no igx_lite/ folder)")
        return root
    here = Path.cwd().resolve()
    for folder in (here, *here.parents):
        if (folder / "pyproject.toml").is_file() and (folder / "igx_lite").is_dir():
            return folder
    package_parent = Path(__file__).resolve().parent.parent
    if (package_parent / "data").is_dir():
        return package_parent
    raise FileNotFoundError(f"cannot find the igx_lite repository above {here}: run from inside it, or set "
                            f"{ROOT_VARIABLE}=/path/to/the/repository")
