"""What :func:`igx_lite.viz.recording.write_episodes` checks: its inputs before any file is touched (one clear
message each), and the recording it wrote, read back before it is renamed into place."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from igx_lite.env import Scene
from igx_lite.rollout import EpisodeTrace


def verify_recording(tmp: Path, path: Path) -> None:
    """Read the recording in ``tmp`` back (its footer and every store) before it becomes ``path``;
    a :class:`igx_lite.checkpoint.WriteError` if it is incomplete, e.g. after a full disk."""
    import warnings

    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # rerun warns, not fails, on a file without its footer
            reader = RrdReader(tmp)
            for entry in [*reader.recordings(), *reader.blueprints()]:
                reader.store(store=entry)
    except Exception as err:  # rerun raises RuntimeError or a warning for a damaged file
        raise write_error(path, f"the recording does not read back: {err}") from None


def write_error(path: Path, why) -> Exception:
    from igx_lite.checkpoint import WriteError

    kept = "the previous file is kept" if path.exists() else "nothing was written"
    return WriteError(f"writing {path} failed ({why}); {kept}")


# ---------------------------------------------------------------------------
# Checking the inputs: one clear message each, before any file is touched
# ---------------------------------------------------------------------------
def check_traces(scene: Scene, traces: list[EpisodeTrace]) -> None:
    if not traces:
        raise ValueError("traces is empty: write_episodes needs at least one EpisodeTrace to record")
    E, A = len(scene.names), scene.n_agents
    for k, trace in enumerate(traces):
        T = trace.length
        positions = np.shape(trace.positions)
        if positions != (T + 1, E, 2):
            raise ValueError(
                f"traces[{k}].positions has shape {positions}; expected (T + 1, n_entities, 2) = "
                f"({T + 1}, {E}, 2): {T} steps, and the scene's {E} entities {scene.names}"
            )
        if np.shape(trace.rewards) != (T, A):
            raise ValueError(
                f"traces[{k}].rewards has shape {np.shape(trace.rewards)}; expected (T, n_agents) = ({T}, {A})"
            )
        for key, values in trace.extras.items():
            if not isinstance(key, str) or not key or key == "extrinsic":
                raise ValueError(
                    f"traces[{k}].extras has the key {key!r}; expected a non-empty name other "
                    "than 'extrinsic' (the rewards are recorded under that name)"
                )
            if np.shape(values) != (T, A):
                raise ValueError(
                    f"traces[{k}].extras[{key!r}] has shape {np.shape(values)}; "
                    f"expected (T, n_agents) = ({T}, {A}), like the rewards"
                )


def as_integers(name: str, values: Sequence[int], n: int) -> np.ndarray:
    array = np.asarray(values)
    if array.shape != (n,):
        raise ValueError(f"{name} has {array.size} entries; expected one per trace, {n}")
    if array.dtype.kind not in "iu":
        raise ValueError(f"{name} = {list(values)!r} is not allowed: expected integers")
    return array.astype(np.int64)


def episode_starts(traces: list[EpisodeTrace], global_steps: Sequence[int] | None) -> np.ndarray:
    """The global step of each episode's frame 0."""
    lengths = np.array([trace.length for trace in traces])
    if global_steps is None:
        return np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])  # T + 1 frames each
    starts = as_integers("global_steps", global_steps, len(traces))
    if starts[0] < 0:
        raise ValueError(f"global_steps[0] = {starts[0]} is not allowed: expected an integer >= 0")
    for k in range(1, len(starts)):
        earliest = starts[k - 1] + lengths[k - 1]  # the previous episode's last frame
        if starts[k] < earliest:
            raise ValueError(
                f"global_steps[{k}] = {starts[k]} overlaps episode {k - 1}, which runs from "
                f"{starts[k - 1]} to {earliest}; expected global_steps[{k}] >= {earliest}"
            )
    return starts


def episode_numbers(traces: list[EpisodeTrace], episodes: Sequence[int] | None) -> np.ndarray:
    if episodes is None:
        return np.arange(len(traces))
    return as_integers("episodes", episodes, len(traces))
