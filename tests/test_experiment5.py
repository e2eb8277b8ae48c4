"""Experiment 5 (notebook 08): its arms differ from experiment 4's Go-Explore arm only where the design says,
on fresh seeds, and a smoke sweep through the command line writes its runs, tables and verdict."""

import dataclasses
import hashlib
import json
import subprocess
import sys
from pathlib import Path

from igx_lite.experiments import exp4, exp5

ROOT = Path(__file__).resolve().parent.parent
DESIGN_CELLS = (2, 3, 4, 5, 6)
"""Notebook 08's design cells: the question, the arms, the comparisons, the seeds and their power, what an
outcome would mean. They were committed before any run of the experiment existed."""
DESIGN_SHA256 = "552b154fc44e5adb8bea14b530bf11aad811ecad43c843b9e9078fcf02e87fc6"


def goexplore_of(label: str):
    arm = next(a for a in exp5.ARMS if a.label == label)
    return exp4.arm_config(arm, 100).goexplore


def test_the_arms_change_only_what_the_design_says_and_use_fresh_seeds():
    live = next(a for a in exp4.ARMS if a.label == "Go-Explore (live)")
    assert exp4.arm_config(live, 100) == exp4.arm_config(next(a for a in exp5.ARMS if a.folder == "ge_live"), 100)
    base = goexplore_of("Go-Explore (live)")
    assert goexplore_of("Matched continuation") == dataclasses.replace(base, start="episode_end")
    assert goexplore_of("Go-Explore (live), no prey") == dataclasses.replace(base, driver="predators")
    paper = goexplore_of("Go-Explore (paper)")
    assert (paper.explore_policy, paper.repeat_prob, paper.arena_only) == ("random", 0.95, False)
    configs = [s.config for s in exp5.exp5_specs(Path("data"))]
    assert {c.seed for c in configs} == set(range(100, 150)) and len(configs) == 250
    assert {c.prey for c in configs} == {"frozen"} and {c.episodes for c in configs} == {exp4.EPISODES}
    assert {c.method for c in configs} == {"maddpg", "ge"}  # no curiosity in experiment 5
    earlier = {int(p.name[len("seed_"):]) for p in (ROOT / "data").glob("**/seed_*") if "exp5" not in p.parts}
    assert not earlier & set(range(100, 150)), "experiment 5's seeds were used by an earlier experiment"


def test_a_smoke_sweep_of_experiment_5_from_the_command_line_writes_its_runs_tables_and_verdict(tmp_path):
    done = subprocess.run([sys.executable, "-m", "igx_lite", "reproduce", "exp5", "--smoke", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "experiment 5: 10 runs (5 arms x 2 seeds, run seeds 100-101), 10 to train" in done.stdout
    stored = json.loads((tmp_path / "exp5" / "results.json").read_text())
    assert stored["analysis"]["primary"]["a"] == "Go-Explore (live)"
    assert stored["analysis"]["primary"]["b"] == "Matched continuation"
    assert len(stored["analysis"]["secondary"]) == 4 and stored["first_seed"] == 100
    assert sorted(p.name for p in (tmp_path / "exp5").iterdir()) == sorted(
        [a.folder for a in exp5.ARMS] + [".lock", "results.json", "results.md"])
    text = (tmp_path / "exp5" / "results.md").read_text()
    assert text.startswith("exp5: ") and "primary: Go-Explore (live) vs End-state continuation" in text  # as shown
    assert "Matched continuation" not in text  # results.json keeps the registered label, the table shows LABELS
    reading = exp5.exp5_reading(stored, tmp_path).splitlines()
    assert reading[0].startswith("1. Primary, Go-Explore (live) minus End-state continuation")  # exp5.LABELS
    assert [line[:3] for line in reading if line[:1].isdigit()] == ["1. ", "2. ", "3. ", "4. ", "5. "]


def test_the_reading_measures_the_continuations_transitions_from_the_committed_summaries():
    """Line 3's means are the runs' own explore_steps, read here independently of exp5_reading."""
    record = json.loads((ROOT / "data" / "exp5" / "results.json").read_text())
    line = next(x for x in exp5.exp5_reading(record, ROOT / "data").splitlines() if x.startswith("3. "))
    for label, folder in (("Matched continuation", "continuation"), ("Go-Explore (live)", "ge_live")):
        steps = [json.loads((ROOT / "data" / "exp5" / folder / f"seed_{m['seed']}" / "summary.json").read_text())
                 ["explore_steps"] for m in record["measures"][label]]
        shown = exp5.LABELS.get(label, label)  # the label written after the results
        assert f"{shown}'s {'phases added ' * (folder == 'continuation')}{sum(steps) / len(steps):,.0f}" in line, (label, line)


def test_the_renamed_label_reaches_every_table_and_reading_and_the_record_keeps_the_registered_one():
    record = json.loads((ROOT / "data" / "exp5" / "results.json").read_text())
    assert "Matched continuation" in record["measures"]  # results.json: as the design registered it
    shown = exp5.relabel(record)
    assert "End-state continuation" in shown["measures"] and "Matched continuation" not in shown["measures"]
    assert shown["analysis"]["primary"]["b"] == "End-state continuation"
    assert exp5.relabel(shown) == shown  # applying it twice changes nothing
    block = exp5.readme_block(ROOT / "data")
    assert "Matched continuation" not in block.replace('"Matched continuation"', "")
    verdict = exp5.verdict(record, ROOT / "data")
    assert verdict.startswith("returning to the archive helps, by the design's test") and "does not isolate" in verdict


def test_notebook_08s_design_cells_are_the_ones_committed_before_the_runs():
    cells = json.loads((ROOT / "notebooks" / "08_experiment5.ipynb").read_text())["cells"]
    design = "\n".join("".join(cells[k]["source"]) for k in DESIGN_CELLS)
    assert hashlib.sha256(design.encode()).hexdigest() == DESIGN_SHA256, "notebook 08's design cells changed"


def resumed_runs(experiment: str) -> set[str]:
    """The committed runs of an experiment that were resumed from a checkpoint, as folders under data/."""
    return {str(path.parent.relative_to(ROOT)) for path in (ROOT / "data" / experiment).glob("*/seed_*/summary.json")
            if json.loads(path.read_text()).get("resumed_at_episode")}


def test_every_resumed_run_of_experiment_5_was_retrained_from_scratch_and_came_out_the_same():
    """data/exp5/recheck_resumed.txt is `recheck`'s table for every run that resumed from a checkpoint."""
    lines = (ROOT / "data" / "exp5" / "recheck_resumed.txt").read_text().splitlines()
    same = {line.split()[0] for line in lines if line.startswith("data/") and line.split()[2:4] == ["same", "same"]}
    resumed = resumed_runs("exp5")
    assert len(resumed) == 12 and resumed <= same, sorted(resumed - same)
