"""The course's schedule: four weeks of notebooks, each with what it asks of a student (exercises, written
questions, points, read from the notebooks' nbgrader metadata) and what it costs to run (from
``data/course/costs.json``, :mod:`igx_lite.course.costs`). ``make readme`` writes the table into ``COURSE.md``
(:func:`write_course_block`)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import nbformat

from igx_lite.course.costs import minutes
from igx_lite.course.editions import is_answer_cell, is_check_cell
from igx_lite.lab.files import read_json

WEEKS = {
    1: ("The game and MADDPG", ("00_the_game", "01_maddpg")),
    2: ("Curiosity and Go-Explore", ("02_curiosity", "03_go_explore")),
    3: ("The paper's three experiments", ("04_experiment1", "05_experiment2", "06_experiment3")),
    4: ("Asking the question again: experiments 4 to 6", ("07_experiment4", "08_experiment5", "09_experiment6")),
}
"""Week -> (its theme, its notebooks in order)."""
README_START = "<!-- course table: written by igx_lite.course.schedule.course_block from notebooks/ and data/course/ -->"
README_END = "<!-- /course table -->"


def graded_cells(notebook: Path) -> dict:
    """The exercises (their check cells) and written questions of ``notebook``, with their points."""
    cells = nbformat.read(notebook, as_version=4).cells
    checks = [c.metadata["nbgrader"].get("points", 0) for c in cells if is_check_cell(c)]
    answers = [c.metadata["nbgrader"].get("points", 0) for c in cells if is_answer_cell(c)]
    return {"checks": len(checks), "check_points": sum(checks), "questions": len(answers),
            "question_points": sum(answers)}


def schedule_rows(notebooks: Path, data: Path) -> list[dict]:
    """One row per notebook of the schedule: its week, what it asks, and its costs (None where not measured)."""
    record = read_json(data / "course" / "costs.json", dict,
                       "measure it again with `python -m igx_lite bench notebooks`")
    rows = []
    for week, (_, names) in WEEKS.items():
        for name in names:
            path = notebooks / f"{name}.ipynb"
            if not path.exists():
                raise FileNotFoundError(f"the schedule names {path}, which does not exist")
            rows.append({"week": week, "notebook": name, **graded_cells(path),
                         **{mode: record["costs"].get(path.name, {}).get(mode) for mode in ("smoke", "full")}})
    return rows


def course_block(notebooks: str | Path = "notebooks", data: str | Path = "data") -> str:
    """COURSE.md's computed table: per week and notebook, what is graded and what running it costs."""
    notebooks, data = Path(notebooks), Path(data)
    rows = schedule_rows(notebooks, data)
    p = read_json(data / "course" / "costs.json", dict, "")["provenance"]
    lines = ["| week | notebook | kind | exercises (points) | written questions (points) | full run | smoke run | "
             "kernel peak (full) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        kind = "doing" if r["checks"] else "reading"
        full, smoke = r["full"], r["smoke"]
        lines.append(f"| {r['week']} | {r['notebook']} | {kind} | {r['checks']} ({r['check_points']:g}) | "
                     f"{r['questions']} ({r['question_points']:g}) | {minutes(full['seconds']) if full else 'not measured'} | "
                     f"{minutes(smoke['seconds']) if smoke else 'not measured'} | "
                     f"{str(full['peak_kernel_mb']) + ' MB' if full else ''} |")
    total = {k: sum(r[k] for r in rows) for k in ("checks", "check_points", "questions", "question_points")}
    full_s = sum(r["full"]["seconds"] for r in rows if r["full"])
    lines.append(f"| | all | | {total['checks']} ({total['check_points']:g}) | {total['questions']} "
                 f"({total['question_points']:g}) | {minutes(full_s)} | | |")
    return (textwrap.fill("Points are read from the notebooks' nbgrader metadata; times and memory were measured by "
            f"`python -m igx_lite bench notebooks` on {p['machine']['cpu']} ({p['machine']['cores']} cores), one notebook "
            "at a time with nothing else running (`data/course/costs.json`, where each entry names the commit and date "
            "it was measured at). A full run is what a student who runs every cell waits for; the smoke run is the "
            "tests' tiny version.", width=116, break_on_hyphens=False, break_long_words=False)
            + "\n\n" + "\n".join(lines))


def write_course_block(page: str | Path = "COURSE.md", notebooks: str | Path = "notebooks",
                       data: str | Path = "data") -> str:
    """Rewrite the computed block of ``page`` (between README_START and README_END); returns what it wrote."""
    page = Path(page)
    text = page.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{page} has no block {README_START} ... {README_END}")
    head, rest = text.split(README_START, 1)
    block = course_block(notebooks, data)
    page.write_text(f"{head}{README_START}\n{block}\n{README_END}{rest.split(README_END, 1)[1]}")
    return block
