"""Checkpoints: saved atomically, loaded safely (``torch.load(weights_only=True)``).

A checkpoint holds plain data only (tensors, numbers, strings, lists, dicts):
networks, optimisers, replay buffer, generator states, counters and metrics.
Loading never runs pickled code.
"""

from __future__ import annotations

import io
from pathlib import Path

import torch

from igx_lite.files import atomic_write_bytes

FORMAT, VERSION = "igx_lite-checkpoint", 1


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read, or does not belong to this run."""


def save_checkpoint(path: str | Path, state: dict) -> Path:
    buffer = io.BytesIO()
    torch.save({"format": FORMAT, "version": VERSION, **state}, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: str | Path, config: dict, normalise=None) -> dict:
    """Read ``path`` and check it was written by a run with exactly this ``config``.

    ``normalise`` (optional) maps a stored config to its current form before comparing.
    """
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
