"""The training loop: deterministic, resumable exactly, and safe with its files."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import small_run

from igx_lite.checkpoint import CheckpointError
from igx_lite.errors import ConfigError
from igx_lite.lab.run_folder import RunFolderError, train_run
from igx_lite.maddpg import MADDPGConfig
from igx_lite.replay import ReplayBuffer
from igx_lite.train import Trainer
from igx_lite.train_config import TrainConfig

SMALL = small_run("maddpg", seed=3, maddpg={"target_update_every": 2})


def without_time(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_the_same_seed_gives_the_same_numbers(tmp_path):
    a = train_run(SMALL, tmp_path / "a", progress=False)
    b = train_run(SMALL, tmp_path / "b", progress=False)
    assert a["test"] == b["test"] and a["updates"] == b["updates"] > 0
    rows_a = list(csv.DictReader(open(tmp_path / "a" / "metrics.csv")))
    rows_b = list(csv.DictReader(open(tmp_path / "b" / "metrics.csv")))
    assert without_time(rows_a) == without_time(rows_b)
    c = train_run(SMALL.with_(seed=4), tmp_path / "c", progress=False)
    assert c["test"] != a["test"], "another seed should give other numbers"


def test_a_run_killed_and_resumed_from_its_checkpoint_ends_with_the_uninterrupted_numbers(tmp_path, monkeypatch):
    whole = train_run(SMALL, tmp_path / "whole", progress=False)

    original = Trainer.run_episode

    def dies_in_episode_5(self):
        if self.episode == 4:  # after the checkpoint at episode 4, in the middle of episode 5
            obs = self.game.reset(seed=0)
            for _ in range(3):  # some work that the kill throws away
                obs, _, _ = self.game.step(self.learner.act(obs, self.act_rng))
                self.env_steps += 1
            raise KeyboardInterrupt
        return original(self)

    monkeypatch.setattr(Trainer, "run_episode", dies_in_episode_5)
    with pytest.raises(KeyboardInterrupt):
        train_run(SMALL, tmp_path / "killed", progress=False)
    assert not (tmp_path / "killed" / "summary.json").exists()
    assert not list((tmp_path / "killed").glob("*.tmp")), "no half-written file is left"
    monkeypatch.setattr(Trainer, "run_episode", original)

    resumed = train_run(SMALL, tmp_path / "killed", resume=True, progress=False)
    assert resumed["resumed_at_episode"] == 4
    assert resumed["test"] == whole["test"]
    assert (resumed["env_steps"], resumed["updates"]) == (whole["env_steps"], whole["updates"])
    rows = lambda d: without_time(list(csv.DictReader(open(tmp_path / d / "metrics.csv"))))  # noqa: E731
    assert rows("killed") == rows("whole")


def test_an_existing_run_is_never_overwritten(tmp_path):
    train_run(SMALL, tmp_path / "r", progress=False)
    with pytest.raises(RunFolderError, match="finished run"):
        train_run(SMALL, tmp_path / "r", progress=False)
    unfinished_run(tmp_path / "u")
    with pytest.raises(RunFolderError, match="--resume"):
        train_run(SMALL, tmp_path / "u", progress=False)


def unfinished_run(folder: Path, episodes: int = 3) -> Path:
    """A run folder holding only the checkpoint of SMALL after a few episodes: what a kill leaves."""
    trainer = Trainer(SMALL)
    for _ in range(episodes):
        trainer.run_episode()
    return trainer.save(folder / "checkpoint.pt")


def test_a_finished_run_keeps_no_checkpoint(tmp_path):
    train_run(SMALL, tmp_path / "r", progress=False)
    assert not (tmp_path / "r" / "checkpoint.pt").exists()
    # A kill between the summary and the deletion leaves one: the next call on the finished folder removes it.
    unfinished_run(tmp_path / "r")
    train_run(SMALL, tmp_path / "r", resume=True, progress=False)
    assert not (tmp_path / "r" / "checkpoint.pt").exists()


def test_a_corrupt_checkpoint_gives_one_clear_error(tmp_path):
    path = unfinished_run(tmp_path / "r")
    path.write_bytes(path.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="not a readable igx_lite checkpoint"):
        Trainer.resume(SMALL, path)


def test_a_checkpoint_of_another_configuration_is_refused_naming_the_fields(tmp_path):
    path = unfinished_run(tmp_path / "r")
    other = SMALL.with_(maddpg=MADDPGConfig(hidden=16, batch_size=32, warmup=40, update_every=5, tau=0.5))
    with pytest.raises(CheckpointError, match=r"maddpg\.tau"):
        Trainer.resume(other, path)


def test_summary_holds_what_the_command_line_promises(tmp_path):
    s = train_run(SMALL, tmp_path / "r", progress=False, command="test")
    on_disk = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert on_disk == s
    for key in ("method", "seed", "episodes", "steps", "train_seconds", "test", "config"):
        assert key in s
    assert set(s["test"]) >= {"prey", "predator_each", "per_agent"} and len(s["test"]["predator_each"]) == 3
    assert TrainConfig.from_dict(s["config"]) == SMALL
    rows = list(csv.DictReader(open(tmp_path / "r" / "metrics.csv")))
    assert [int(r["episode"]) for r in rows] == [2, 4, 6]
    assert {"eval_return_agent_0", "train_return_adversary_0", "critic_loss_agent_0", "seconds"} <= set(rows[0])


def test_training_episodes_and_evaluation_use_different_fixed_seeds():
    t = Trainer(SMALL)
    t.run_episode()
    first = t.game.snapshot()
    t.game.reset(seed=SMALL.seed * 1_000_000)
    assert not np.array_equal(first.pos, t.game.pos) or first.t == 20
    evals = t.play_greedy([10, 11])
    assert np.array_equal(evals, t.play_greedy([10, 11])), "greedy evaluation is deterministic"


@pytest.mark.parametrize("changes, field", [({"seed": 1000}, "seed"), ({"method": "ppo"}, "method"),
                                            ({"eval_every": 3}, "checkpoint_every")])
def test_bad_training_options_raise_a_clear_error(changes, field):
    with pytest.raises(ConfigError, match=field):
        SMALL.with_(**changes)


def test_the_replay_buffer_overwrites_the_oldest_rows_when_full():
    buf = ReplayBuffer(3, n_agents=2, obs_dim=2)
    for k in range(5):
        buf.add(np.full((2, 2), k), np.array([k % 5, 0]), np.array([k, -k]), np.full((2, 2), k + 1))
    assert len(buf) == 3 and sorted(buf.rewards[:, 0].tolist()) == [2, 3, 4]
    obs, actions, rewards, next_obs = buf.sample(50, np.random.default_rng(0))
    assert obs.shape == (50, 2, 2) and actions.shape == rewards.shape == (50, 2)
    assert set(rewards[:, 0].tolist()) <= {2.0, 3.0, 4.0}
    np.testing.assert_array_equal(next_obs.numpy(), obs.numpy() + 1)


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "igx_lite", *args], capture_output=True, text=True)


def test_the_command_line_trains_a_run_into_its_folder(tmp_path):
    ok = run_cli("train", "--episodes", "4", "--steps", "10", "--eval-every", "2", "--checkpoint-every", "2",
                 "--test-episodes", "2", "--batch-size", "16", "--warmup", "16", "--out", str(tmp_path / "r"), "--quiet")
    assert ok.returncode == 0, ok.stderr
    # The checkpoint (replay buffer, critics, optimisers) is deleted once the run is finished.
    assert {p.name for p in (tmp_path / "r").iterdir()} == {"summary.json", "metrics.csv", "model.pt", ".lock"}
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["config"]["maddpg"]["batch_size"] == 16 and summary["steps"] == 10


@pytest.mark.parametrize("bad, says", [(["--episodes", "0"], "positive integer"), (["--tau", "0"], "tau"),
                                       (["--view-radius", "-1"], "view_radius"), (["--seed", "5000"], "seed"),
                                       (["--method", "ppo"], "invalid choice")])
def test_bad_command_line_arguments_give_one_message_and_exit_2(tmp_path, capsys, bad, says):
    from igx_lite.lab.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["train", "--out", str(tmp_path / "bad"), "--quiet", *bad])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and says in err and "Traceback" not in err
    assert not (tmp_path / "bad").exists()


def test_the_command_line_refuses_to_overwrite_a_finished_run(tmp_path, capsys):
    from igx_lite.lab.cli import main

    train_run(SMALL, tmp_path / "r", progress=False)
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--episodes", "4", "--out", str(tmp_path / "r"), "--quiet"])
    assert exit_.value.code == 2 and "already holds" in capsys.readouterr().err


def test_a_run_that_could_never_start_learning_is_refused():
    with pytest.raises(ConfigError, match="learning would never start"):
        Trainer(SMALL.with_(episodes=1))  # 20 transitions < warmup 40


def test_resuming_a_finished_run_returns_its_summary_untouched_and_an_empty_folder_has_nothing_to_resume(tmp_path):
    first = train_run(SMALL, tmp_path / "r", progress=False)
    before = (tmp_path / "r" / "summary.json").read_text()
    assert train_run(SMALL, tmp_path / "r", resume=True, progress=False) == first
    assert (tmp_path / "r" / "summary.json").read_text() == before
    with pytest.raises(RunFolderError, match="nothing to resume"):
        train_run(SMALL, tmp_path / "empty", resume=True, progress=False)


def test_a_checkpoint_saved_between_evaluations_resumes_exactly(tmp_path):
    whole = Trainer(SMALL)
    whole.train(progress=False)
    part = Trainer(SMALL)
    part.train(progress=False, on_episode=lambda t: t.save(tmp_path / "mid.pt") if t.episode == 3 else None)
    resumed = Trainer.resume(SMALL, tmp_path / "mid.pt")
    assert resumed.episode == 3 and len(resumed._returns) == 1
    resumed.train(progress=False)
    assert without_time(resumed.metrics) == without_time(whole.metrics)


def test_result_files_are_readable_by_everyone(tmp_path):
    import os
    import stat

    from igx_lite.lab.files import atomic_write_json

    path = atomic_write_json(tmp_path / "x.json", {"a": 1})
    assert stat.S_IMODE(os.stat(path).st_mode) & 0o044 == 0o044


def test_the_repository_is_found_from_inside_it_from_igx_root_and_otherwise_named_clearly(tmp_path, monkeypatch):
    from igx_lite.lab.files import repository_root

    repo = Path(__file__).resolve().parent.parent
    monkeypatch.delenv("IGX_ROOT", raising=False)
    monkeypatch.chdir(repo / "notebooks")
    assert repository_root() == repo
    monkeypatch.chdir(tmp_path)  # a notebook copied out: the installed package's repository
    assert repository_root() == repo
    monkeypatch.setenv("IGX_ROOT", str(repo))
    assert repository_root() == repo
    monkeypatch.setenv("IGX_ROOT", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="IGX_ROOT"):
        repository_root()
