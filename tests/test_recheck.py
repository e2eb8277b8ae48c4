"""python -m igx_lite recheck: a finished run retrained from its summary gives the same files, and a changed
file is named."""

import json
import subprocess
import sys

import torch
from conftest import small_run

from igx_lite.lab.recheck import format_recheck, recheck, reproduced
from igx_lite.lab.run_folder import train_run


def test_a_finished_run_retrained_from_its_summary_is_the_same_and_a_changed_one_is_not(tmp_path):
    train_run(small_run("icm", seed=2), tmp_path / "a", progress=False)
    train_run(small_run("igx", seed=3), tmp_path / "b", progress=False)
    results = recheck([tmp_path / "a", tmp_path / "b"], scratch=tmp_path / "scratch", workers=2, progress=False)
    assert [reproduced(r) for r in results] == [True, True] and all(r["model"] for r in results)
    assert "2 of 2 runs reproduced exactly" in format_recheck(results)

    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    summary["test"]["contacts_per_episode"] += 0.01  # a hand-edited result
    (tmp_path / "b" / "summary.json").write_text(json.dumps(summary))
    rows = (tmp_path / "a" / "metrics.csv").read_text().splitlines()
    rows[2] = rows[2].replace(",", ",9", 1)  # a changed number in the second evaluation
    (tmp_path / "a" / "metrics.csv").write_text("\n".join(rows) + "\n")
    model = torch.load(tmp_path / "a" / "model.pt", weights_only=True)
    first = next(iter(model["actors"]))
    model["actors"][first] = model["actors"][first].clone()
    model["actors"][first].view(-1)[0] += 1e-7  # one weight, a little
    torch.save(model, tmp_path / "a" / "model.pt")
    done = subprocess.run([sys.executable, "-m", "igx_lite", "recheck", str(tmp_path / "a"), str(tmp_path / "b"),
                           "--out", str(tmp_path / "scratch2")], capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    lines = done.stdout.splitlines()
    assert not lines[0].startswith("note:")  # trained and retrained on this machine
    assert lines[1].split()[2:5] == ["DIFFERENT", "same", "DIFFERENT"]  # a: metrics, results, model
    assert lines[2].startswith("    first departs at episode 4, ")  # the second evaluation (every 2 episodes)
    assert lines[3].split()[2:5] == ["same", "DIFFERENT", "same"]  # b
    committed = summary["test"]["contacts_per_episode"]
    assert lines[4] == (f"    metrics the same; contacts_per_episode: {committed:g} committed, "
                        f"{committed - 0.01:g} retrained ({-0.01:+.4g})"), lines[4]
    assert "0 of 2 runs reproduced exactly" in done.stdout


def test_a_run_trained_on_another_machine_is_said_to_be_so_up_front(tmp_path):
    """A run whose provenance names another CPU: the table says so before it says DIFFERENT."""
    from igx_lite.lab.recheck import compare_runs

    train_run(small_run("maddpg", seed=4), tmp_path / "a", progress=False)
    train_run(small_run("maddpg", seed=5), tmp_path / "b", progress=False)  # another seed: another run
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    summary["provenance"]["machine"]["cpu"] = "Some Other CPU"
    (tmp_path / "a" / "summary.json").write_text(json.dumps(summary))
    result = compare_runs(tmp_path / "a", tmp_path / "b")
    assert not result["same_build"] and not reproduced(result)
    lines = format_recheck([result]).splitlines()
    assert lines[0].startswith("note: 1 of 1 runs were trained on another machine or library build (cpu Some Other CPU")
    assert "DIFFERENT is expected" in lines[1] and lines[4].endswith("(another machine)")
    assert lines[5].startswith("    first departs at episode 2, ")


def test_a_folder_without_a_finished_run_is_one_clear_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "igx_lite", "recheck", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "holds no finished run" in done.stderr and "Traceback" not in done.stderr


def test_metrics_that_are_nan_in_both_runs_are_the_same(tmp_path):
    """An evaluation before the warm-up has no update, so its losses are NaN, in the run and in its retrain."""
    config = small_run("maddpg", seed=4).with_(eval_every=1, checkpoint_every=2)
    train_run(config, tmp_path / "a", progress=False)
    assert "nan" in (tmp_path / "a" / "metrics.csv").read_text().splitlines()[1]
    [result] = recheck([tmp_path / "a"], scratch=tmp_path / "scratch", workers=1, progress=False, batch_seeds=1)
    assert reproduced(result) and result["first_difference"] is None


def test_a_model_saved_before_a_config_field_existed_is_compared_on_what_it_holds(tmp_path):
    """model.pt of an older run lacks fields added to the config since (their defaults): the recheck compares the
    weights and the config with those fields filled in, so such a run is not called different for it; a stored
    value that differs still is."""
    from igx_lite.lab.recheck import compare_runs

    train_run(small_run("igx", seed=4), tmp_path / "a", progress=False)
    train_run(small_run("igx", seed=4), tmp_path / "b", progress=False)
    model = torch.load(tmp_path / "a" / "model.pt", weights_only=True)
    del model["config"]["goexplore"]["fill"]  # as saved before GoExploreConfig.fill existed
    torch.save(model, tmp_path / "a" / "model.pt")
    assert compare_runs(tmp_path / "a", tmp_path / "b")["model"] is True
    model["config"]["goexplore"]["explore_steps"] += 1
    torch.save(model, tmp_path / "a" / "model.pt")
    assert compare_runs(tmp_path / "a", tmp_path / "b")["model"] is False
