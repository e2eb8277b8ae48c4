"""The course's two editions: the committed notebooks are the instructor edition, and nbgrader writes the
student edition from them.

In the instructor edition every exercise cell holds its solution between ``### BEGIN SOLUTION`` and
``### END SOLUTION`` and is marked as a solution cell in nbgrader's metadata; the check cell after it is
marked read-only. Every notebook also asks a written question: a locked Markdown cell with the question, then
an answer cell (Markdown, nbgrader's "manually graded answer", with points) holding the model answer and the
rubric between the same markers; the student edition shows ``TEXT_STUB`` there instead. ``nbgrader generate_assignment`` (nbgrader's own tool, run by :func:`write_student`)
replaces each solution with ``raise NotImplementedError``, locks the check cells and clears every output.
Cells tagged :data:`SOLUTIONS_ONLY` (the kit's own answer worked by hand after an exercise) are left out of the
student edition; the solutions release (:func:`write_solutions`, for after the deadline) keeps them and the
solutions, without the hidden tests and the rubrics. Nothing else changes: every cell but the checks runs, and
each check fails saying "not written yet" until its exercise is filled in. Each check cell is an autograded test cell with points in its metadata, so nbgrader's
``autograde`` and ``validate`` count an unwritten or wrong exercise as failed.

:func:`instructor_solutions` runs the solution cells on their own, for the tests of the checks.
"""

from __future__ import annotations

import linecache
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

import nbformat

from igx_lite.lab.files import repository_root

BEGIN, END = "### BEGIN SOLUTION", "### END SOLUTION"
STUB = "raise NotImplementedError  # your code here"
"""What a solution becomes in the student edition (nbgrader's ``ClearSolutions.code_stub``)."""
TEXT_STUB = "YOUR ANSWER HERE"
"""What a written answer's model answer and rubric become in the student edition (``ClearSolutions.text_stub``)."""
RUBRIC = ("**Rubric", "Full", "Partial", "None")
"""What every answer cell's solution holds, in this order after its model answer: the rubric's heading and its
three levels (a full, a partial and a wrong answer)."""

SOLUTIONS_ONLY = "solutions-release"
"""The tag of cells that show an exercise's answer: in the instructor edition and the solutions release only."""

ASSIGNMENT = "student"
"""nbgrader's name for the assignment: the folder it reads the instructor edition from and writes to."""


def notebooks_folder() -> Path:
    return repository_root() / "notebooks"


def solution_cells(notebook: Path) -> list[nbformat.NotebookNode]:
    """The code cells of ``notebook`` that nbgrader's metadata marks as solutions."""
    nb = nbformat.read(notebook, as_version=4)
    return [c for c in nb.cells if c.cell_type == "code" and c.metadata.get("nbgrader", {}).get("solution")]


def defined_functions(notebook: Path, grade_id: str) -> list[str]:
    """The functions that ``notebook``'s solution cell ``grade_id`` defines, in order (none if it has no such cell)."""
    return [name for cell in solution_cells(notebook) if cell.metadata["nbgrader"].get("grade_id") == grade_id
            for name in re.findall(r"^def (\w+)", cell.source, flags=re.M)]


def answer_cells(notebook: Path) -> list[nbformat.NotebookNode]:
    """The written answers of ``notebook``: Markdown cells that nbgrader's metadata marks as graded solutions."""
    nb = nbformat.read(notebook, as_version=4)
    return [c for c in nb.cells if is_answer_cell(c)]


def is_answer_cell(cell) -> bool:
    """Whether a cell is a written answer: a manually graded Markdown solution cell with points."""
    grading = cell.metadata.get("nbgrader", {})
    return cell.cell_type == "markdown" and bool(grading.get("solution")) and bool(grading.get("grade"))


def is_check_cell(cell) -> bool:
    """Whether a cell is an exercise's check: an autograded test cell in nbgrader's metadata, or (before points were
    given) a locked code cell that is not a solution."""
    grading = cell.metadata.get("nbgrader", {})
    return cell.cell_type == "code" and not grading.get("solution") and bool(grading.get("grade") or grading.get("locked"))


def exercise_notebooks(folder: Path | None = None) -> list[Path]:
    """The notebooks of ``folder`` (the instructor edition) that hold at least one exercise."""
    return [p for p in sorted((folder or notebooks_folder()).glob("*.ipynb")) if solution_cells(p)]


def graded_notebooks(folder: Path | None = None) -> list[Path]:
    """The notebooks of ``folder`` (the instructor edition) that hold anything graded: an exercise or a question."""
    return [p for p in sorted((folder or notebooks_folder()).glob("*.ipynb")) if solution_cells(p) or answer_cells(p)]


def instructor_solutions(folder: Path | None = None) -> SimpleNamespace:
    """Every function the solution cells define, by name (``solutions.critic_target``, ...).

    Each notebook's solution cells run in order in one namespace of their own, as in the notebook (the
    exploration phase calls the notebook's ``selection_weights``). Their source is registered with
    :mod:`linecache`, so :func:`inspect.getsource` finds it, as it does for a notebook cell."""
    found = {}
    for notebook in exercise_notebooks(folder):
        namespace: dict = {"__name__": f"instructor_{notebook.stem}"}
        for k, cell in enumerate(solution_cells(notebook)):
            filename = f"<{notebook.name}: solution cell {k}>"
            linecache.cache[filename] = (len(cell.source), None, cell.source.splitlines(True), filename)
            exec(compile(cell.source, filename, "exec"), namespace)
        found.update({name: value for name, value in namespace.items()
                      if callable(value) and getattr(value, "__module__", None) == namespace["__name__"]})
    return SimpleNamespace(**found)


def is_instructor_solution(fn) -> bool:
    """Whether ``fn``'s source is the instructor edition's solution (it holds the solution markers)."""
    import inspect

    try:
        return BEGIN in inspect.getsource(fn)
    except (OSError, TypeError):
        return False


NBGRADER_CONFIG = f"""\
c = get_config()  # noqa: F821 (nbgrader's configuration file)
c.ClearSolutions.code_stub = {{"python": {STUB!r}}}
c.ClearSolutions.text_stub = {TEXT_STUB!r}
c.CourseDirectory.source_directory = "source"
c.CourseDirectory.release_directory = "release"
"""


def refuse_leaks(written: list[Path], leaks: tuple[str, ...], edition: str) -> list[Path]:
    """``written``, once none of its files holds any of ``leaks``; else raise, naming the file and the leak."""
    for path in written:
        text = path.read_text()
        for leak in leaks:
            if leak in text:
                raise RuntimeError(f"{path}: {edition} still holds {leak!r}")
    return written


def without_solutions_only(nb: nbformat.NotebookNode) -> nbformat.NotebookNode:
    """``nb`` less its cells tagged :data:`SOLUTIONS_ONLY`."""
    nb.cells = [c for c in nb.cells if SOLUTIONS_ONLY not in c.metadata.get("tags", [])]
    return nb


def write_solutions(out: Path, source: Path | None = None) -> list[Path]:
    """Write the solutions release into ``out``: the instructor edition with its solutions and worked answers, its
    model answers without their rubrics, and without the hidden tests (nbgrader's ``ClearHiddenTests``) or the
    solution markers; the stored outputs as committed, but those of the checks (they name the edition)."""
    from nbgrader.preprocessors import ClearHiddenTests

    source = Path(source or notebooks_folder())
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for notebook in sorted(source.glob("*.ipynb")):
        nb, _ = ClearHiddenTests().preprocess(nbformat.read(notebook, as_version=4), {})
        for cell in nb.cells:
            if is_answer_cell(cell):
                cell.source = cell.source.split(RUBRIC[0])[0]
            if cell.metadata.get("nbgrader", {}).get("solution") or is_check_cell(cell):
                cell.source = "\n".join(line for line in cell.source.splitlines() if line.strip() not in (BEGIN, END))
                if cell.cell_type == "code" and is_check_cell(cell):
                    cell.outputs = []
            cell.metadata.pop("nbgrader", None)
        nbformat.write(nb, out / notebook.name)
        written.append(out / notebook.name)
    return refuse_leaks(written, (BEGIN, END, "HIDDEN TESTS", RUBRIC[0]), "the solutions release")


def write_student(out: Path, source: Path | None = None) -> list[Path]:
    """Write the student edition of the notebooks in ``source`` (the instructor edition) into ``out``.

    Runs ``nbgrader generate_assignment`` in a scratch course folder (nbgrader's layout: ``source/`` in,
    ``release/`` out), with no gradebook database. Raises if a solution or an import of one survives."""
    source = Path(source or notebooks_folder())
    notebooks = sorted(source.glob("*.ipynb"))
    if not notebooks:
        raise FileNotFoundError(f"no notebooks in {source}")
    out = Path(out)
    with tempfile.TemporaryDirectory(prefix="igx_student_") as scratch:
        course = Path(scratch)
        (course / "nbgrader_config.py").write_text(NBGRADER_CONFIG)
        assignment = course / "source" / ASSIGNMENT
        assignment.mkdir(parents=True)
        for notebook in notebooks:
            shutil.copy2(notebook, assignment / notebook.name)
        command = [sys.executable, "-m", "nbgrader", "generate_assignment", ASSIGNMENT, "--no-db", "--force",
                   "--log-level=WARN"]
        done = subprocess.run(command, cwd=course, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"nbgrader generate_assignment failed ({done.returncode}):\n{done.stdout}{done.stderr}")
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for notebook in notebooks:
            target = out / notebook.name
            released = nbformat.read(course / "release" / ASSIGNMENT / notebook.name, as_version=4)
            nbformat.write(without_solutions_only(released), target)
            written.append(target)
    return refuse_leaks(written, (BEGIN, END, "course.solutions", "import solutions"), "the student edition")
