"""Experiment 6 (notebook 09): its arms differ from one another only in where their phases start, every phase arm
adds the same transitions per episode, its seeds are fresh, and a smoke sweep through the command line writes its
runs, tables, equal-data check and reading."""

import dataclasses
import hashlib
import json
import subprocess
import sys
from pathlib import Path

from igx_lite.experiments import exp4, exp6

ROOT = Path(__file__).resolve().parent.parent
DESIGN_CELLS = (3, 4, 5, 6, 7, 8)
"""Notebook 09's design cells: the question and the arms, the equal-data rule, the comparisons, the seeds and their
power, what an outcome would mean. They were committed before any run of the experiment existed."""
DESIGN_SHA256 = "412196de33ee233fd354ad5af671c03da68cb831b3e39aa59807723e1be20c4d"


def goexplore_of(label: str):
    return exp4.arm_config(next(a for a in exp6.ARMS if a.label == label), 200).goexplore


def test_the_arms_differ_only_in_where_a_phase_starts_and_use_fresh_seeds():
    live = exp4.arm_config(next(a for a in exp4.ARMS if a.label == "Go-Explore (live)"), 200).goexplore
    archive = goexplore_of("Archive start")
    assert archive == dataclasses.replace(live, explore_steps=32, fill=True)
    assert goexplore_of("End-state start") == dataclasses.replace(archive, start="episode_end")
    assert goexplore_of("Earlier start") == dataclasses.replace(archive, start="earlier")
    configs = [s.config for s in exp6.exp6_specs(Path("data"))]
    assert {c.seed for c in configs} == set(range(200, 280)) and len(configs) == 320
    assert {c.prey for c in configs} == {"frozen"} and {c.episodes for c in configs} == {exp4.EPISODES}
    assert {c.method for c in configs} == {"maddpg", "ge"}  # no curiosity in experiment 6
    earlier = {int(p.name[len("seed_"):]) for p in (ROOT / "data").glob("**/seed_*") if "exp6" not in p.parts}
    assert not earlier & set(range(200, 280)), "experiment 6's seeds were used by an earlier experiment"


def test_a_smoke_sweep_of_experiment_6_writes_its_runs_tables_and_a_reading_with_equal_data(tmp_path):
    done = subprocess.run([sys.executable, "-m", "igx_lite", "reproduce", "exp6", "--smoke", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "experiment 6: 8 runs (4 arms x 2 seeds, run seeds 200-201), 8 to train" in done.stdout
    stored = json.loads((tmp_path / "exp6" / "results.json").read_text())
    assert (stored["analysis"]["primary"]["a"], stored["analysis"]["primary"]["b"]) == exp6.PRIMARY
    assert len(stored["analysis"]["secondary"]) == 4 and stored["first_seed"] == 200
    assert sorted(p.name for p in (tmp_path / "exp6").iterdir()) == sorted(
        [a.folder for a in exp6.ARMS] + [".lock", "results.json", "results.md"])
    check = exp6.equal_data_check(stored, tmp_path)
    assert check == {"runs": 6, "off": [], "per_episode": [5]}  # the smoke runs' phases: 5 steps per episode
    reading = exp6.exp6_reading(stored, tmp_path).splitlines()
    assert reading[0].startswith("1. Primary, Archive start minus End-state start")
    assert reading[1] == "2. Equal data: 6 phase-arm runs checked at every evaluation; 5 phase transitions per " \
                         "training episode in every one."
    assert [line[:3] for line in reading if line[:1].isdigit()] == ["1. ", "2. ", "3. ", "4. "]
    # A run whose metrics show other phase data is named by the check.
    run = tmp_path / "exp6" / "earlier" / "seed_201" / "summary.json"
    summary = json.loads(run.read_text())
    run.write_text(json.dumps({**summary, "explore_steps": summary["explore_steps"] - 1}))
    assert exp6.equal_data_check(stored, tmp_path)["off"] == ["Earlier start seed 201"]


def test_notebook_09s_design_cells_are_the_ones_committed_before_the_runs():
    cells = json.loads((ROOT / "notebooks" / "09_experiment6.ipynb").read_text())["cells"]
    design = "\n".join("".join(cells[k]["source"]) for k in DESIGN_CELLS)
    assert hashlib.sha256(design.encode()).hexdigest() == DESIGN_SHA256, "notebook 09's design cells changed"
