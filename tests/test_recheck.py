"""python -m igx_lite recheck: a finished run retrained from its summary gives the same files, and a changed
file is named."""

import json
import subprocess
import sys

import torch
from conftest import small_run

from igx_lite.recheck import format_recheck, recheck, reproduced
from igx_lite.runs import train_run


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
    assert lines[1].split()[2:5] == ["DIFFERENT", "same", "DIFFERENT"]  # a: metrics, results, model
    assert lines[2].split()[2:5] == ["same", "DIFFERENT", "same"]  # b
    assert "0 of 2 runs reproduced exactly" in done.stdout


def test_a_folder_without_a_finished_run_is_one_clear_error(tmp_path):
    done = subprocess.run([sys.executable, "-m", "igx_lite", "recheck", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "holds no finished run" in done.stderr and "Traceback" not in done.stderr
