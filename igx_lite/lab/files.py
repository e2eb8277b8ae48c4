"""Files and folders of results: checked JSON reads and writes, output folders checked before any work,
the temporaries a killed write left, the repository's own folder, where a run finds the files its config
names (:func:`input_path`), and one writer per folder (a lock).

Every problem with a file or folder is a :class:`igx_lite.checkpoint.FileError` whose message names the
file, says what is wrong with it and what to do; the command line prints it as one line.

A run folder or a sweep folder is locked while it is written: the lock is ``<folder>/.lock``, held with
``filelock`` (an ``flock`` the system drops when the holder dies, so a killed run never leaves a folder
locked). While it holds the lock, the holder writes who it is into the file, so that a second writer's
message can name it::

    with folder_lock(out, "run"):
        ...  # train, write metrics, checkpoint and summary
"""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import shutil
import socket
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import filelock

import igx_lite
from igx_lite.checkpoint import TEMPORARY_SUFFIX, FileError, atomic_write_bytes
from igx_lite.train_config import ROOT


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """``obj`` as indented JSON in ``path``, whole or not at all."""
    return atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=False) + "\n").encode())


def write_if_changed(path: str | Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` (atomically) unless the file already holds exactly these bytes; True if
    written. The main job rewrites nothing that did not change, so a checkout it ran in stays clean."""
    path = Path(path)
    if path.is_file() and path.read_bytes() == data:
        return False
    atomic_write_bytes(path, data)
    return True


def without(value: Any, keys: frozenset[str]) -> Any:
    """``value`` with every dict entry named in ``keys`` removed, at any depth."""
    if isinstance(value, dict):
        return {k: without(v, keys) for k, v in value.items() if k not in keys}
    if isinstance(value, list):
        return [without(v, keys) for v in value]
    return value


def write_record(path: str | Path, record: dict, volatile: tuple[str, ...] = ()) -> bool:
    """Write a JSON record unless the file holds the same one. Entries named in ``volatile`` (at any depth:
    timings, the date and machine of a rebuild) do not count: a record that differs only there is kept as it
    is, with its own timings and provenance. True if written."""
    path, keys = Path(path), frozenset(volatile)
    if path.is_file() and keys:
        try:
            old = json.loads(path.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, ValueError):
            old = None
        if isinstance(old, dict) and without(old, keys) == without(json.loads(json.dumps(record)), keys):
            return False
    return write_if_changed(path, (json.dumps(record, indent=2, sort_keys=False) + "\n").encode())


SOURCES = "sources.json"
"""Beside files drawn from runs (recordings): which bytes each was drawn from, ``name -> sha256``."""


def digest(paths: list[Path]) -> str:
    """The sha256 of the files ``paths``, in order, as hex."""
    h = hashlib.sha256()
    for path in paths:
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def drawn_from(target: Path, sources: list[Path]) -> bool:
    """Whether ``target`` exists and was drawn from ``sources`` as they are now (``SOURCES`` beside it says
    so). A rerun recording is stamped with a new id each time it is written, so drawing it again from the
    same runs would change its bytes and nothing it shows: the main job draws one only when it is missing or
    its runs changed. A target already there with no entry is taken as drawn from today's sources, and
    entered (delete it to draw it again)."""
    target = Path(target)
    record_path = target.parent / SOURCES
    record = read_json(record_path, dict, "delete it: it is written again") if record_path.exists() else {}
    if not target.exists():
        return False
    now = digest(sources)
    if target.name not in record:
        note_drawn(target, sources, now)
        return True
    return record[target.name] == now


def note_drawn(target: Path, sources: list[Path], now: str | None = None) -> None:
    """Enter in ``SOURCES`` that ``target`` was just drawn from ``sources``."""
    record_path = Path(target).parent / SOURCES
    record = read_json(record_path, dict, "delete it: it is written again") if record_path.exists() else {}
    record[Path(target).name] = now or digest(sources)
    write_if_changed(record_path, (json.dumps(dict(sorted(record.items())), indent=2) + "\n").encode())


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

    Call it only while holding the folder's lock (:func:`folder_lock`): then no write is in flight.
    """
    folder = Path(folder)
    stale = [p for p in folder.glob(f".*{TEMPORARY_SUFFIX}") if p.is_file()]
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


PACKAGE = Path(igx_lite.__file__).resolve().parent
"""The ``igx_lite`` package's own folder (its rooms are folders inside it)."""
RUNS_VARIABLE = "IGX_RUNS"
"""An environment variable naming the folder the notebooks write their own runs and recordings into."""
ROOT_VARIABLE = "IGX_ROOT"
"""An environment variable naming the repository, for notebooks run from outside it."""


def runs_folder() -> Path:
    """Where the notebooks write their own runs and recordings: ``$IGX_RUNS`` if set; else, in a checkout of
    one's own, the repository's ``runs/``, which git ignores; else (a checkout shared by a class, owned by
    someone else or not writable) a folder of this user's own, :func:`user_runs_folder`, so that no two users
    write into one folder. A folder inside the repository but outside ``runs/`` (``data/``, the notebooks) is
    refused: a notebook run never writes into tracked paths."""
    named = os.environ.get(RUNS_VARIABLE)
    default = repository_root() / "runs"
    if not named:
        return default if own_checkout(repository_root()) else user_runs_folder()
    folder = Path(named).expanduser().resolve()
    root = repository_root().resolve()
    if folder.is_relative_to(root) and not folder.is_relative_to(default.resolve()):
        raise FileError(f"{RUNS_VARIABLE}={named!r} lies inside the repository's tracked files ({root}): choose a "
                        f"folder outside it, or under {default}")
    return folder


def own_checkout(root: Path) -> bool:
    """Whether this user owns the checkout at ``root`` and may write into it (else it is shared, as on a hub)."""
    return root.stat().st_uid == os.getuid() and os.access(root, os.W_OK)


def reproduce_folder(smoke: bool = False) -> Path:
    """Where ``reproduce`` writes when no ``--out`` is given: ``data`` (``runs/smoke`` in smoke mode) in the
    checkout, or, where this user may not write there (a shared or read-only checkout, as on a hub), this user's
    own folder (platformdirs); for ``data``, a copy of the checkout's ``data/``, brought up to date at every call,
    so that the committed runs are found and nothing is trained again. One line says which."""
    root = repository_root()
    if own_checkout(root) and os.access(root / "data", os.W_OK):
        return Path("runs/smoke" if smoke else "data")
    mine = user_folder()
    if smoke:
        folder = mine / "runs" / "smoke"
    else:
        folder = mine / "data"
        shutil.copytree(root / "data", folder, dirs_exist_ok=True, copy_function=shutil.copy2)
    print(f"this checkout ({root}) is not this user's to write: reproduce writes into {folder}"
          + ("" if smoke else ", a copy of its data/ (the committed runs are not trained again)"))
    return folder


def user_folder() -> Path:
    """This user's own folder for the kit, where the platform keeps a program's data (platformdirs:
    ``~/.local/share/igx_lite`` on Linux)."""
    import platformdirs

    return platformdirs.user_data_path("igx_lite")


def user_runs_folder() -> Path:
    """This user's own folder for the notebooks' runs (``runs`` in :func:`user_folder`)."""
    return user_folder() / "runs"


def shown(path: str | Path) -> Path:
    """A path as a reader types it from the repository root: relative when inside the repository, else as is."""
    path, root = Path(path).resolve(), repository_root().resolve()
    return path.relative_to(root) if path.is_relative_to(root) else path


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
    package_parent = PACKAGE.parent
    if (package_parent / "data").is_dir():
        return package_parent
    raise FileNotFoundError(f"cannot find the igx_lite repository above {here}: run from inside it, or set "
                            f"{ROOT_VARIABLE}=/path/to/the/repository")


INPUTS_VARIABLE = "IGX_INPUTS"
"""Where a run executed away from the repository (on a Ray worker, :mod:`igx_lite.lab.cluster`) finds the
files its config names: the driver ships them into this folder under their relative paths."""


def input_root() -> Path:
    """Where the relative paths a config names start: ``$IGX_INPUTS`` where that is set, else the repository
    (``igx_lite.train_config.ROOT``, the folder above the package)."""
    return Path(os.environ.get(INPUTS_VARIABLE) or ROOT)


def input_path(name: str) -> Path:
    """The file a config names (``prey_model``), absolute or relative to :func:`input_root`."""
    return input_root() / name  # an absolute name replaces the root


LOCK = ".lock"
"""The lock file's name inside the folder it guards."""


class FolderLockedError(FileError):
    """Another process is writing into the folder."""


def holder_text() -> str:
    """Who this process is, as the lock file records it: pid, host, start time and command."""
    now = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return f"pid {os.getpid()} on {socket.gethostname()} since {now}: {' '.join(sys.argv) or 'python'}\n"


@contextmanager
def folder_lock(folder: str | Path, what: str = "run") -> Iterator[Path]:
    """Hold ``folder``'s lock for the block (creating the folder); refuse at once if another process holds it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK
    lock = filelock.FileLock(path, timeout=0)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise FolderLockedError(
            f"{folder} is being written by another process ({_holder(path)}; lock file {path}): "
            f"wait for that {what} to end, or choose another folder"
        ) from None
    try:
        with open(path, "w") as f:  # the lock is on the file, not its content: rewriting it is safe
            f.write(holder_text())
        yield path
    finally:
        lock.release()


def _holder(path: Path) -> str:
    try:
        text = path.read_text().strip()
    except (OSError, UnicodeDecodeError):
        text = ""
    return text or "holder unknown"
