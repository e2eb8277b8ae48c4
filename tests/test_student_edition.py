"""The student edition, as `make student` writes it with nbgrader: no solution left, every check cell locked,
and, run in smoke mode with nothing filled in, every notebook with exercises runs top to bottom while each
check says "not written yet" and none says "correct"."""

import re

import nbformat
import pytest

from igx_lite.course import editions

INSTRUCTOR = editions.notebooks_folder()


@pytest.fixture(scope="module")
def student(tmp_path_factory):
    out = tmp_path_factory.mktemp("student")
    return out, editions.write_student(out)


def test_every_notebook_has_a_student_edition_with_its_solutions_replaced_by_the_stub(student):
    out, written = student
    assert sorted(p.name for p in written) == sorted(p.name for p in INSTRUCTOR.glob("*.ipynb"))
    exercises = editions.exercise_notebooks()
    assert [p.name for p in exercises] == [p.name for p in sorted(INSTRUCTOR.glob("0[0-8]_*.ipynb"))]  # 00-08
    assert editions.graded_notebooks() == sorted(INSTRUCTOR.glob("*.ipynb"))  # a written question in every one
    for notebook in editions.graded_notebooks():
        mine = nbformat.read(out / notebook.name, as_version=4)
        theirs = editions.without_solutions_only(nbformat.read(notebook, as_version=4))
        assert len(mine.cells) == len(theirs.cells)
        for got, was in zip(mine.cells, theirs.cells):
            grading = was.metadata.get("nbgrader", {})
            assert not got.get("outputs"), "the student edition has no stored outputs"
            if editions.is_answer_cell(was):  # a written answer: the model answer and rubric replaced by the stub
                assert got.source.strip() == editions.TEXT_STUB and got.metadata.get("editable") is not False
            elif grading.get("solution"):
                assert editions.BEGIN in was.source and editions.BEGIN not in got.source
                n_functions = len(re.findall(r"^def ", was.source, flags=re.M))
                assert got.source.count(editions.STUB) == n_functions
                # what is outside the solution (imports, signature, docstring) is kept
                assert was.source.split(editions.BEGIN)[0] in got.source
            elif grading.get("locked") and was.cell_type == "markdown":  # a question: as it is, locked
                assert got.source == was.source and got.metadata.get("editable") is False
            elif grading.get("locked"):  # a check: as it is, less its hidden tests (they run only when graded)
                visible = re.sub(r"\n?### BEGIN HIDDEN TESTS.*?### END HIDDEN TESTS", "", was.source, flags=re.S)
                assert got.source.strip() == visible.strip() and got.metadata.get("editable") is False
                assert "recheck" not in got.source and "HIDDEN" not in got.source
            else:
                assert got.source == was.source


def test_the_worked_answers_after_the_exercises_are_in_the_solutions_release_only(student, tmp_path):
    """The kit's version of each exercise of 01-03, worked by hand, is not in the student edition: no cell of it
    there, and none of its lines; the solutions release holds them, with the solutions and the model answers, and
    no hidden test, rubric or solution marker."""
    out, _ = student
    released = editions.write_solutions(tmp_path / "solutions")
    for stem, n_worked in (("01_maddpg", 6), ("02_curiosity", 6), ("03_go_explore", 2)):
        instructor = nbformat.read(INSTRUCTOR / f"{stem}.ipynb", as_version=4)
        worked = [c for c in instructor.cells if editions.SOLUTIONS_ONLY in c.metadata.get("tags", [])]
        assert len(worked) == n_worked
        student_text = (out / f"{stem}.ipynb").read_text()
        assert "The kit's version" not in student_text
        for cell in worked:
            lines = [line for line in cell.source.splitlines() if len(line.strip()) > 30]
            assert lines and not any(json_line(line) in student_text for line in lines), cell.source[:120]
        solutions = nbformat.read(tmp_path / "solutions" / f"{stem}.ipynb", as_version=4)
        assert [c.source for c in worked] == [c.source for c in solutions.cells
                                              if editions.SOLUTIONS_ONLY in c.metadata.get("tags", [])]
    for path in released:
        text = path.read_text()
        assert "BEGIN SOLUTION" not in text and "HIDDEN TESTS" not in text and "**Rubric" not in text
    model = nbformat.read(tmp_path / "solutions" / "01_maddpg.ipynb", as_version=4)
    assert any("**Model answer.**" in c.source for c in model.cells)
    assert any("def critic_target(" in c.source and "raise NotImplementedError" not in c.source for c in model.cells)


def json_line(line: str) -> str:
    """A line of source as it is written inside a notebook file (JSON-escaped, without its quotes)."""
    import json

    return json.dumps(line)[1:-1]


def test_the_student_edition_speaks_to_the_student(student):
    """No cell of it points to the instructor's copy or to outputs it does not hold."""
    out, written = student
    for path in written:
        for cell in nbformat.read(path, as_version=4).cells:
            for phrase in ("instructor edition", "stored in this file", "BEGIN SOLUTION"):
                assert phrase not in cell.source, (path.name, phrase, cell.source[:200])


def test_the_student_edition_with_nothing_filled_in_fails_every_check_as_not_written_and_nothing_else(student,
                                                                                                    monkeypatch, tmp_path):
    """Run top to bottom (errors allowed, as a student's "run all" is not), every check cell fails saying its
    exercise is not written yet (so graded, it scores nothing), no other cell fails, and no check says correct."""
    from nbclient import NotebookClient

    out, _ = student
    monkeypatch.setenv("IGX_SMOKE", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("IGX_RUNS", str(tmp_path / "runs"))
    for notebook in editions.exercise_notebooks():
        nb = nbformat.read(out / notebook.name, as_version=4)
        NotebookClient(nb, timeout=600, kernel_name="python3", allow_errors=True,
                       resources={"metadata": {"path": str(out)}}).execute()
        text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
        for cell in (c for c in nb.cells if c.cell_type == "code"):
            errors = [o for o in cell.outputs if o.output_type == "error"]
            if editions.is_check_cell(cell):
                assert errors and errors[0].ename == "NotWritten" and "not written yet" in errors[0].evalue, \
                    (notebook.name, cell.source[:200], errors)
            else:
                assert not errors, (notebook.name, cell.source[:200], errors)
        assert ": correct (" not in text, notebook.name


def _defined(notebook):
    return {m for c in editions.solution_cells(notebook) for m in re.findall(r"^def (\w+)", c.source, flags=re.M)}


def test_a_student_edition_of_a_folder_without_notebooks_is_refused(tmp_path):
    with pytest.raises(FileNotFoundError, match="no notebooks"):
        editions.write_student(tmp_path / "out", source=tmp_path)


def test_the_student_command_refuses_an_output_folder_whose_parent_is_missing(tmp_path, capsys):
    from igx_lite.lab.cli import main

    with pytest.raises(SystemExit) as done:
        main(["student", "--out", str(tmp_path / "missing" / "student")])
    assert done.value.code == 2 and "its parent folder does not exist" in capsys.readouterr().err
