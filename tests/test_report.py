"""igx_lite.experiments.report: what notebooks 04-06 show, read from the committed data/ (nothing is trained)."""

import json

import numpy as np
import pytest

from igx_lite.experiments.exp4_report import folded
from igx_lite.experiments.report import Report, interval
from igx_lite.experiments.statistics import ci95, smallest_detectable_difference
from igx_lite.experiments.verdicts import Verdict, compare_values, judge
from igx_lite.lab.files import repository_root

DATA = repository_root() / "data"


@pytest.fixture(scope="module")
def exp1():
    return Report("exp1", DATA)


def test_the_table_holds_every_column_with_the_numbers_of_results_json(exp1):
    table = exp1.table().splitlines()
    assert len(table) == 2 + len(exp1.exp.columns)
    results = json.loads((DATA / "default" / "results.json").read_text())["groups"]
    for row, (label, group) in zip(table[2:], exp1.exp.columns.items()):
        assert row.startswith(f"| {label}, `{group}` | {len(results[group]['seeds'])} |")
        assert interval(results[group]["test_prey"]) in row and interval(results[group]["test_predator"]) in row


def test_a_verdict_follows_the_interval_rule_and_welchs_test(capsys):
    apart = compare_values("a", [10.0, 11.0, 12.0], [0, 1, 2], "b", [0.0, 1.0, 2.0], [0, 1, 2], "prey")
    assert apart.sign == 1 and apart.lean == 1 and apart.p < 0.05
    assert "HIGHER (intervals apart" in capsys.readouterr().out and judge(apart, +1).startswith("SUPPORTED")
    assert judge(apart, -1).startswith("CONTRADICTED")
    overlap = compare_values("a", [0.0, 5.0, 10.0], [0, 1, 2], "b", [1.0, 4.0, 9.0], [0, 1, 2], "prey")
    assert overlap.sign == 0 and overlap.lean == 0 and judge(overlap, +1) == "NOT SHOWN (intervals overlap)"
    assert "Welch's test alone" in judge(Verdict(0, -1, 0.01), +1)


def test_the_report_compares_the_committed_seeds(exp1, capsys):
    v = exp1.compare("I-Go-Explore", "ICM", "prey")
    a, b = exp1.groups["long_igx50"]["test_prey"], exp1.groups["long_icm"]["test_prey"]
    (ma, ha), (mb, hb) = ci95(a), ci95(b)
    assert v.sign == (1 if ma - ha > mb + hb else -1 if ma + ha < mb - hb else 0)
    out = capsys.readouterr().out
    assert f"{ma:8.2f} +/- {ha:6.2f}" in out and "paper: -268.83 vs -786.62" in out
    # What the seeds could have seen: the power analysis at the two groups' pooled spread.
    sd = np.sqrt((np.var(a, ddof=1) + np.var(b, ddof=1)) / 2)
    assert exp1.smallest_detectable("I-Go-Explore", "ICM") == smallest_detectable_difference(sd, len(a), len(b)) > 0


def test_the_provenance_names_every_run_and_the_baseline(exp1):
    text = exp1.describe()
    n = sum(len(exp1.groups[g]["seeds"]) for g in exp1.groups_needed)
    assert text.startswith(f"data/default, this experiment: {n} runs") and "random play:" in text
    assert "Intel" in exp1.provenance["machine"] or "AMD" in exp1.provenance["machine"]


def test_a_missing_results_file_names_the_command_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="python -m igx_lite reproduce exp2"):
        Report("exp2", tmp_path)


def test_experiment_4_is_shown_only_when_complete_and_its_conclusion_follows_the_analysis(tmp_path):
    from igx_lite.experiments.exp4 import ARMS, PRIMARY, SECONDARY, analyse_arms
    from igx_lite.experiments.exp4_report import exp4_conclusion, exp4_status

    done, record, complete = exp4_status(tmp_path)  # nothing there yet
    assert record is None and not complete and set(done.values()) == {0}
    rng = np.random.default_rng(0)
    measures = {arm.label: [{"test_contacts": float(c), "auc": float(c), "first_reliable_catch": 100.0}
                            for c in rng.normal(5.0 + (arm.label == PRIMARY[0]) * 3.0, 1.0, 12)] for arm in ARMS}
    analysis = analyse_arms(measures, PRIMARY, SECONDARY)
    text = exp4_conclusion({"seeds": 12, "episodes": 2000, "smoke": False, "analysis": analysis})
    p = analysis["primary"]
    lines = text.splitlines()
    assert p["verdict"] == "HELPS" and f"difference of {p['difference']:+.2f}" in lines[1] and "HELPS" in lines[1]
    assert "I-Go-Explore (live) vs MADDPG on auc" in lines[4]  # significant here, after Holm's correction
    assert "ICM (live) vs MADDPG" not in lines[4] and "SMOKE" not in text
    smoke = exp4_conclusion({"seeds": 12, "episodes": 2000, "smoke": True, "analysis": analysis})
    assert smoke.startswith("SMOKE RUN")


def test_the_readmes_experiment_4_block_is_what_the_committed_data_give(tmp_path):
    from igx_lite.experiments.exp4_report import README_END, README_START, readme_block, write_readme_block

    text = (repository_root() / "docs" / "results.md").read_text()
    block = text.split(README_START, 1)[1].split(README_END, 1)[0].strip()
    assert block == folded(readme_block(DATA)), "docs/results.md's experiment-4 block is stale: run `make readme`"
    copy = tmp_path / "README.md"
    copy.write_text("# title\n" + README_START + "\nold\n" + README_END + "\ntail\n")
    write_readme_block(copy, DATA)
    assert copy.read_text() == f"# title\n{README_START}\n{folded(readme_block(DATA))}\n{README_END}\ntail\n"
    (tmp_path / "other.md").write_text("no block here\n")
    with pytest.raises(ValueError, match="has no such block"):
        write_readme_block(tmp_path / "other.md", DATA)


def test_the_readme_carries_experiment_5s_state_as_data_holds_it():
    """The README's experiment-5 block is what igx_lite.experiments.exp5.readme_block computes from data/: a
    stale count of finished runs, or a verdict the data do not hold, fails here (run `make readme`)."""
    from igx_lite.experiments.exp5 import README_END, README_START, readme_block

    text = (repository_root() / "docs" / "results.md").read_text()
    block = text.split(README_START, 1)[1].split(README_END, 1)[0].strip()
    assert block == folded(readme_block(DATA)), "docs/results.md's experiment-5 block is stale: run `make readme`"


def test_the_readme_carries_experiment_6s_state_as_data_holds_it():
    """Likewise experiment 6's block (igx_lite.experiments.exp6.readme_block): while its sweep runs, the count of
    finished runs; once every run is in, its verdict."""
    from igx_lite.experiments.exp6 import README_END, README_START, readme_block

    text = (repository_root() / "docs" / "results.md").read_text()
    block = text.split(README_START, 1)[1].split(README_END, 1)[0].strip()
    assert block == folded(readme_block(DATA)), "docs/results.md's experiment-6 block is stale: run `make readme`"


def test_a_reproduction_on_another_machine_is_read_arm_by_arm_against_the_first():
    """The committed experiment 4 against a copy in which one arm caught 12 more per episode on every seed
    (a second machine's record): the verdict line, and only that arm named as differing, by Holm."""
    import copy

    from igx_lite.experiments.exp4_report import reproduction_reading

    first = json.loads((repository_root() / "data" / "exp4" / "results.json").read_text())
    second = copy.deepcopy(first)
    second["provenance"]["machine"]["cpu"] = "Another CPU"
    for m in second["measures"]["ICM (live)"]:
        m["test_contacts"] += 12.0  # (its analysis left as it was: the arm-by-arm lines read the measures)
    text = reproduction_reading(first, second)
    lines = text.splitlines()
    assert lines[0].startswith("1. Primary, I-Go-Explore (live) against MADDPG: on the Intel(R) Xeon(R) Processor, -2.81")
    assert lines[0].endswith("The same verdict.")  # the primary does not involve the shifted arm
    icm = next(line for line in lines if line.strip().startswith("ICM (live):"))
    assert "15.15 and 27.15, +12.00" in icm and "Holm p = 0.00" in icm
    numbered = {line[:2]: line for line in lines if line[:1].isdigit()}  # the reading's lines by number
    assert numbered["5."] == "5. The machines differ detectably for ICM (live)."
    assert numbered["6."].startswith("6. Seed by seed") and "ICM (live) +1.00" in numbered["6."]  # shifted, not reordered
    assert "5. No arm differs" in reproduction_reading(first, copy.deepcopy(first))
    # 7: both machines' primary intervals (the same here: the shifted arm is not in the primary comparison);
    # 8: the arm that caught most on each: the same, since the shifted arm (27.15) is still not the best.
    assert numbered["7."].startswith("7. The primary comparison on both sweeps together") and "[-8.69, +3.07]" in numbered["7."]
    assert "a gain of up to 3.1 or a loss of up to 8.7" in numbered["7."] and "not pooled" in numbered["7."]
    assert numbered["8."].startswith("8. The arm that caught most: on the Intel(R) Xeon(R) Processor, I-Go-Explore (paper)")
    assert "on the Another CPU, I-Go-Explore (paper) (39.70)" in numbered["8."] and "The same arm on both" in numbered["8."]
    second["measures"].pop("MADDPG")
    with pytest.raises(ValueError, match="different arms"):
        reproduction_reading(first, second)
