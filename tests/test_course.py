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


def test_every_notebook_is_measured_in_both_modes_and_the_points_add_up():
    record = json.loads((ROOT / "data" / "course" / "costs.json").read_text())
    rows = schedule.schedule_rows(ROOT / "notebooks", ROOT / "data")
    assert all(r["smoke"] and r["full"] for r in rows), [r["notebook"] for r in rows if not (r["smoke"] and r["full"])]
    assert all(r["full"]["seconds"] > 0 and r["full"]["peak_kernel_mb"] > 50 for r in rows)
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
