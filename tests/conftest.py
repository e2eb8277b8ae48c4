"""Shared fixtures: mpe2's simple_tag_v3, the reference the game is checked against."""

import numpy as np
import pytest
import torch
from mpe2 import simple_tag_v3

# One torch thread, as the kit's training uses: with two, small ops crawl on a busy 2-core machine.
torch.set_num_threads(1)


def mpe2_world_arrays(ref):
    """Positions (E, 2) and agent velocities (A, 2) of an mpe2 simple_tag env."""
    world = ref.unwrapped.world
    pos = np.array([e.state.p_pos for e in world.entities])
    vel = np.array([a.state.p_vel for a in world.agents])
    return pos, vel


@pytest.fixture
def make_mpe2():
    """Build mpe2 parallel envs that are closed after the test."""
    envs = []

    def make(**kwargs):
        env = simple_tag_v3.parallel_env(**kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


def metrics_without_time(path):
    """metrics.csv lines with the wall-time column (the last) dropped: what must match between runs."""
    return [",".join(line.split(",")[:-1]) for line in path.read_text().splitlines()]


def kill_run(config, out, monkeypatch, die_at: int = 4) -> None:
    """Train ``config`` into ``out`` and kill it at the start of episode ``die_at + 1`` (after the checkpoint
    at episode ``die_at``): the folder then holds an unfinished run."""
    from igx_lite.lab.run_folder import train_run
    from igx_lite.train import Trainer

    original = Trainer.run_episode

    def dies(self):
        if self.episode == die_at:
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(Trainer, "run_episode", dies)
    with pytest.raises(KeyboardInterrupt):
        train_run(config, out, progress=False)
    monkeypatch.setattr(Trainer, "run_episode", original)


def assert_a_killed_run_resumes_exactly(config, tmp_path, monkeypatch, die_at: int = 4):
    """Kill a run in episode ``die_at + 1`` (after a checkpoint), resume it, and compare with ``tmp_path/whole``."""
    from igx_lite.lab.run_folder import train_run

    whole = __import__("json").loads((tmp_path / "whole" / "summary.json").read_text())
    kill_run(config, tmp_path / "killed", monkeypatch, die_at)
    resumed = train_run(config, tmp_path / "killed", resume=True, progress=False)
    assert resumed["resumed_at_episode"] == die_at
    assert resumed["test"] == whole["test"]
    assert metrics_without_time(tmp_path / "killed" / "metrics.csv") == metrics_without_time(tmp_path / "whole" / "metrics.csv")


def small_run(method: str = "maddpg", seed: int = 0, **changes):
    """A training run small enough for tests: 6 episodes of 20 steps, an update every 5 steps."""
    from igx_lite.env import GameConfig
    from igx_lite.maddpg import MADDPGConfig
    from igx_lite.train_config import TrainConfig

    maddpg = MADDPGConfig(**{"hidden": 16, "batch_size": 32, "warmup": 40, "update_every": 5, **changes.pop("maddpg", {})})
    return TrainConfig(method=method, episodes=6, seed=seed, game=GameConfig(max_steps=20), eval_every=2,
                       eval_episodes=2, test_episodes=3, checkpoint_every=2, maddpg=maddpg, **changes)


def needs_sandbox(what: str) -> None:
    """Skip the calling test where bubblewrap cannot make a sandbox here, saying why; fail it instead where
    ``IGX_REQUIRE_SANDBOX=1`` (``.ci/run``), so that CI cannot skip it."""
    import os

    from igx_lite.course import sandbox

    missing = sandbox.unavailable()
    if missing is None:
        return
    if os.environ.get("IGX_REQUIRE_SANDBOX") == "1":
        pytest.fail(f"bubblewrap is needed {what}: {missing}")
    pytest.skip(f"no sandbox here ({what}): {missing}")
