"""The course's schedule (docs/course.md): every notebook in one week, its points read from the notebooks, its costs
measured by `bench notebooks`, and the page's table what `make readme` computes."""

import json
from pathlib import Path

import nbformat
import pytest

from igx_lite.course import costs, schedule
from igx_lite.course.editions import notebooks_folder

ROOT = Path(__file__).resolve().parent.parent


def test_the_schedule_holds_every_notebook_once_in_order():
    names = [n for _, notebooks in schedule.WEEKS.values() for n in notebooks]
    assert names == sorted(p.stem for p in notebooks_folder().glob("*.ipynb"))
    assert list(schedule.WEEKS) == [1, 2, 3, 4]


def test_the_course_page_holds_the_table_make_readme_computes():
    page = (ROOT / "docs" / "course.md").read_text()
    block = page.split(schedule.README_START, 1)[1].split(schedule.README_END, 1)[0].strip()
    assert block == schedule.course_block(ROOT / "notebooks", ROOT / "data").strip(), "run `make readme`"


def test_the_teaching_page_holds_the_hub_sizing_make_readme_computes():
    page = (ROOT / "docs" / "teaching.md").read_text()
    block = page.split(schedule.HUB_START, 1)[1].split(schedule.HUB_END, 1)[0].strip()
    assert block == schedule.hub_block(ROOT / "notebooks", ROOT / "data").strip(), "run `make readme`"


def test_the_class_budget_of_every_week_fits_sixty_students_on_a_16_core_hub_in_a_two_hour_lab():
    rows = [r for r in schedule.hub_rows(ROOT / "notebooks", ROOT / "data") if r["budget"] == "class"]
    sixty = next(r for r in rows if r["students"] == 60)
    assert sixty["cores"] <= 16 and sixty["core_minutes"] <= 16 * 120 / 60, sixty
    # The arithmetic the page states: students x core-seconds / lab seconds, rounded up.
    assert sixty["cores"] == -(-int(60 * sixty["core_minutes"] * 60) // (120 * 60))


def test_every_notebook_is_measured_in_every_budget_and_the_points_add_up():
    record = json.loads((ROOT / "data" / "course" / "costs.json").read_text())
    rows = schedule.schedule_rows(ROOT / "notebooks", ROOT / "data")
    missing = [(r["notebook"], m) for r in rows for m in costs.MODES if not r[m]]
    assert not missing, missing
    assert all(r[m]["seconds"] > 0 and r[m]["peak_kernel_mb"] > 50 and "load" in r[m] for r in rows for m in costs.MODES)
    assert "host" not in record["provenance"]["machine"]
    points = 0
    for path in sorted(notebooks_folder().glob("*.ipynb")):
        for cell in nbformat.read(path, as_version=4).cells:
            grading = cell.metadata.get("nbgrader", {})
            if grading.get("grade"):
                points += grading.get("points", 0)
    assert sum(r["check_points"] + r["question_points"] for r in rows) == points > 0


def test_a_notebook_is_measured_in_smoke_mode_without_touching_the_file(tmp_path):
    notebook = tmp_path / "tiny.ipynb"
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import os\nassert os.environ.get('IGX_SMOKE') == '1'\nx = bytearray(10**7)")]
    nbformat.write(nb, notebook)
    before = notebook.read_bytes()
    record = costs.measure([notebook], modes=("smoke",), out=tmp_path / "costs.json", progress=False)
    cost = record["costs"]["tiny.ipynb"]["smoke"]
    assert cost["seconds"] > 0 and cost["peak_kernel_mb"] >= 10 and notebook.read_bytes() == before
    # Full mode has no IGX_SMOKE: the notebook's assertion fails, and the error names the notebook and the mode.
    with pytest.raises(RuntimeError, match="tiny.ipynb failed in full mode"):
        costs.measure([notebook], modes=("full",), out=tmp_path / "costs.json", progress=False, merge=True)
    # --only: a second notebook joins the record; the first keeps its entry and says when it was measured.
    other = tmp_path / "other.ipynb"
    nbformat.write(nbformat.v4.new_notebook(), other)
    merged = costs.measure([other], modes=("smoke",), out=tmp_path / "costs.json", progress=False, merge=True)
    assert set(merged["costs"]) == {"tiny.ipynb", "other.ipynb"}
    assert merged["costs"]["tiny.ipynb"]["smoke"] == cost and "measured" in merged["costs"]["tiny.ipynb"]


def test_every_notebook_prints_what_it_costs_in_every_budget_at_its_top():
    record = json.loads((ROOT / "data" / "course" / "costs.json").read_text())
    for path in sorted(notebooks_folder().glob("*.ipynb")):
        cells = nbformat.read(path, as_version=4).cells
        printing = [k for k, c in enumerate(cells) if f'cost_summary("{path.name}")' in c.source]
        assert len(printing) == 1 and printing[0] <= 9, (path.name, printing)  # after 08's and 09's design cells
        text = costs.cost_summary(path.name, record)
        assert record["provenance"]["machine"]["cpu"] in text and "not measured" not in text, text
        for mode in costs.MODES:
            cost = record["costs"][path.name][mode]
            assert f"  {mode:5s}  {costs.minutes(cost['seconds']):>7s}, kernel peak memory {cost['peak_kernel_mb']} MB" in text
