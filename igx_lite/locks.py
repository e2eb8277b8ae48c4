"""One writer per folder (plumbing): a run folder or a sweep folder is locked while it is written.

The lock is ``<folder>/.lock``, held with ``filelock`` (an ``flock`` the system drops when the
holder dies, so a killed run never leaves a folder locked). While it holds the lock, the holder
writes who it is into the file, so that a second writer's message can name it.

    with folder_lock(out, "run"):
        ...  # train, write metrics, checkpoint and summary
"""

from __future__ import annotations

import datetime
import os
import socket
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import filelock

from igx_lite.files import FileError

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
