"""Checkpoints: saved atomically, loaded safely (``torch.load(weights_only=True)``).

A checkpoint holds plain data only (tensors, numbers, strings, lists, dicts):
networks, optimisers, replay buffer, generator states, counters and metrics.
Loading never runs pickled code.

Saving atomically means: into a temporary file beside the checkpoint, then renamed over it, so that a
run killed mid-write leaves the previous checkpoint, never half of a new one (:func:`atomic_write_bytes`;
every file the kit writes goes through it). A failed write is a :class:`WriteError` that names the file.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from typing import BinaryIO
from pathlib import Path


TEMPORARY_SUFFIX = ".tmp"
"""Temporary files are ``.<name>.<random>.tmp`` beside their final name (:func:`atomic_write_bytes`)."""


class FileError(RuntimeError):
    """A file or folder that cannot be read or written as it is; the message says which and what to do."""


class WriteError(FileError):
    """A write that failed (disk full, file too large, no permission); the previous file is kept."""


_UMASK = os.umask(0)
os.umask(_UMASK)  # reading the umask means setting it; put it back at once


def atomic_write(path: str | Path, write: Callable[[BinaryIO], None],
                 check: Callable[[Path], None] | None = None) -> Path:
    """Write a file at ``path`` by calling ``write(f)`` on a temporary file in the same folder, then ``os.replace``.

    A crash leaves either the old file or the new one, never a partial one. ``check(tmp)``, if given, reads
    the written temporary file back before it takes the name; whatever it raises stops the write. ``write``
    streams into the file, so a large checkpoint is never held in memory a second time as bytes.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX)
    except OSError as err:
        raise WriteError(f"cannot write {path}: {err.strerror or err}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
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


def atomic_write_bytes(path: str | Path, data: bytes, check: Callable[[Path], None] | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_write`); the file's size is checked before ``check``."""

    def complete(tmp: Path) -> None:
        if os.path.getsize(tmp) != len(data):  # checked before it takes the final name
            raise OSError(f"{os.path.getsize(tmp)} of {len(data)} bytes written")
        if check is not None:
            check(tmp)

    return atomic_write(path, lambda f: f.write(data), complete)


FORMAT, VERSION = "igx_lite-checkpoint", 1


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read, or does not belong to this run."""


def save_checkpoint(path: str | Path, state: dict) -> Path:
    import torch  # here, not at the top: the file helpers below serve modules that never touch torch (notebook 00)

    # Straight into the file: through io.BytesIO and bytes, a checkpoint whose replay buffer holds a
    # 2,000-episode run (112 MB) took two more copies of it at once.
    def write(f: BinaryIO) -> None:
        recorded = _WriteErrors(f)
        try:
            torch.save({"format": FORMAT, "version": VERSION, **state}, recorded)
        except RuntimeError:  # torch reports a failed write (disk full, file too large) as its own error
            if recorded.error is not None:
                raise recorded.error from None  # the OSError that says why, as atomic_write_bytes would raise it
            raise

    return atomic_write(path, write)


class _WriteErrors:
    """A binary file that remembers the ``OSError`` its ``write`` raised (torch.save replaces it with its own)."""

    def __init__(self, file: BinaryIO) -> None:
        self.file, self.error = file, None

    def write(self, data: bytes) -> int:
        try:
            return self.file.write(data)
        except OSError as err:
            self.error = err
            raise

    def flush(self) -> None:
        self.file.flush()


def load_checkpoint(path: str | Path, config: dict, normalise=None) -> dict:
    """Read ``path`` and check it was written by a run with exactly this ``config``.

    ``normalise`` (optional) maps a stored config to its current form before comparing.
    """
    import torch  # here, not at the top: see save_checkpoint

    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, weights_only=True)
    except Exception as err:  # torch raises many kinds for a damaged file
        raise CheckpointError(f"{path} is not a readable igx_lite checkpoint ({type(err).__name__}: {err})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an igx_lite checkpoint")
    if state.get("version") != VERSION:
        raise CheckpointError(f"{path} has checkpoint version {state.get('version')}; this kit reads {VERSION}")
    stored = state.get("config", {})
    if not isinstance(stored, dict):
        raise CheckpointError(f"{path} holds no run config; delete it to train the run again from the start")
    if normalise is not None and isinstance(stored, dict):
        try:
            stored = normalise(stored)
        except (TypeError, ValueError):
            pass  # reported as a difference below
    if stored != config:
        diff = sorted(config_differences(stored, config))
        raise CheckpointError(
            f"{path} belongs to a run with another configuration; differing fields: {', '.join(diff)}. "
            "Resume with the same options, or train into a new --out folder."
        )
    return state


def config_differences(a: dict, b: dict, where: str = "in the checkpoint", prefix: str = "") -> list[str]:
    """The fields where config dicts ``a`` (stored ``where``) and ``b`` (now) differ, as text."""
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, dict) and isinstance(y, dict):
            out += config_differences(x, y, where, f"{prefix}{key}.")
        elif x != y:
            out.append(f"{prefix}{key} ({x!r} {where}, {y!r} now)")
    return out
