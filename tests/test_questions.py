"""The written questions: one or more in every notebook, each a locked question cell followed by a manually graded
answer cell with points, whose instructor edition holds a model answer and a three-level rubric, and whose
student edition holds nothing of either."""

import json
import re

import nbformat
import pytest

from igx_lite.course import editions

NOTEBOOKS = sorted(editions.notebooks_folder().glob("*.ipynb"))


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_every_notebook_asks_a_written_question_with_points_a_model_answer_and_a_rubric(notebook):
    cells = nbformat.read(notebook, as_version=4).cells
    answers = [k for k, c in enumerate(cells) if editions.is_answer_cell(c)]
    assert answers, f"{notebook.name} asks no written question"
    for k in answers:
        question, answer = cells[k - 1], cells[k]
        grading = answer.metadata["nbgrader"]
        assert question.cell_type == "markdown" and question.metadata["nbgrader"]["locked"], "a question comes first"
        points = re.search(r"\((\d+) points\)", question.source)
        assert points and int(points.group(1)) == grading["points"] >= 1, "the question states its points"
        assert grading["grade_id"] == f"answer_{notebook.stem[:2]}" + ("" if k == answers[0] else f"_{k}")
        body = answer.source.split(editions.BEGIN, 1)[1].split(editions.END, 1)[0]
        assert answer.source.strip().startswith(editions.BEGIN) and answer.source.strip().endswith(editions.END)
        model, rubric = body.split(editions.RUBRIC[0], 1)
        assert "**Model answer.**" in model and len(model.split()) >= 40, "a model answer, in full"
        levels = [rubric.find(f"- {level} (") for level in editions.RUBRIC[1:]]
        assert -1 not in levels and levels == sorted(levels), "the rubric's three levels, full to none"
        assert f"- Full ({grading['points']})" in rubric and "- None (0)" in rubric


def test_the_grade_ids_of_the_course_are_unique():
    ids = [c.metadata["nbgrader"]["grade_id"] for p in NOTEBOOKS for c in nbformat.read(p, as_version=4).cells
           if c.metadata.get("nbgrader", {}).get("grade_id")]
    assert len(ids) == len(set(ids))


def test_the_student_edition_holds_no_model_answer_and_no_rubric(tmp_path):
    written = editions.write_student(tmp_path / "student")
    for path in written:
        text = json.dumps([c["source"] for c in json.loads(path.read_text())["cells"]])
        assert "Model answer" not in text and "**Rubric" not in text, path.name
        nb = nbformat.read(path, as_version=4)
        answers = [c for c in nb.cells if editions.is_answer_cell(c)]
        assert answers and all(c.source.strip() == editions.TEXT_STUB for c in answers), path.name
