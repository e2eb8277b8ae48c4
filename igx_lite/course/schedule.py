"""The course's schedule: four weeks of notebooks, each with what it asks of a student (exercises, written
questions, points, read from the notebooks' nbgrader metadata) and what it costs to run in each budget (from
``data/course/costs.json``, :mod:`igx_lite.course.costs`). ``make readme`` writes the table into docs/course.md
(:func:`write_course_block`) and the hub's size for a class into docs/teaching.md (:func:`write_hub_block`)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import nbformat

from igx_lite.course.costs import MODES, minutes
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
HUB_START = "<!-- hub sizing: written by igx_lite.course.schedule.hub_block from data/course/costs.json -->"
HUB_END = "<!-- /hub sizing -->"
LAB_MINUTES = 120
"""A week's lab, in minutes."""
HUB_STUDENTS = (20, 60, 120)
"""Class sizes the hub table is computed for."""
HUB_CORES = 16
"""The hub whose wait the table shows when every student starts the same notebook at once."""
OPEN_NOTEBOOKS = 2
"""Kernels a student keeps running at once: the notebook in hand and the one before it in the schedule (a kernel
holds its memory until it is shut down)."""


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
                         **{mode: record["costs"].get(path.name, {}).get(mode) for mode in MODES}})
    return rows


def _time(cost: dict | None) -> str:
    return minutes(cost["seconds"]) if cost else "not measured"


def week_seconds(rows: list[dict]) -> dict:
    """Week -> budget -> the seconds its notebooks' own cells take, run one after another (None where one of them
    was not measured in that budget)."""
    weeks: dict = {}
    for r in rows:
        for mode in MODES:
            total = weeks.setdefault(r["week"], {}).get(mode, 0.0)
            weeks[r["week"]][mode] = None if total is None or r[mode] is None else total + r[mode]["seconds"]
    return weeks


def course_block(notebooks: str | Path = "notebooks", data: str | Path = "data") -> str:
    """docs/course.md's computed part: per week and notebook, what is graded and what running it costs in each
    budget; then, per week, the lab time its runs take."""
    notebooks, data = Path(notebooks), Path(data)
    rows = schedule_rows(notebooks, data)
    p = read_json(data / "course" / "costs.json", dict, "")["provenance"]
    lines = ["| week | notebook | kind | exercises (points) | written questions (points) | smoke run | class run | "
             "full run | kernel peak (class / full) |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        kind = "doing" if r["checks"] else "reading"
        peaks = " / ".join(f"{r[m]['peak_kernel_mb']} MB" if r[m] else "?" for m in ("class", "full"))
        lines.append(f"| {r['week']} | {r['notebook']} | {kind} | {r['checks']} ({r['check_points']:g}) | "
                     f"{r['questions']} ({r['question_points']:g}) | {_time(r['smoke'])} | {_time(r['class'])} | "
                     f"{_time(r['full'])} | {peaks} |")
    total = {k: sum(r[k] for r in rows) for k in ("checks", "check_points", "questions", "question_points")}
    sums = {m: (None if any(r[m] is None for r in rows) else {"seconds": sum(r[m]["seconds"] for r in rows)})
            for m in MODES}
    lines.append(f"| | all | | {total['checks']} ({total['check_points']:g}) | {total['questions']} "
                 f"({total['question_points']:g}) | {_time(sums['smoke'])} | {_time(sums['class'])} | "
                 f"{_time(sums['full'])} | |")
    weeks = week_seconds(rows)
    plan = ["| week | smoke | class | full |", "|---|---|---|---|"]
    for week, (theme, _) in WEEKS.items():
        plan.append(f"| {week}: {theme} | " + " | ".join(
            minutes(weeks[week][m]) if weeks[week][m] is not None else "not measured" for m in MODES) + " |")
    loads = sorted({r[m]["load"] for r in rows for m in MODES if r[m] and "load" in r[m]})
    load = f"with the machine's load average between {loads[0]} and {loads[-1]} meanwhile" if loads else \
        "with nothing else running"
    text = textwrap.fill(
        "Points are read from the notebooks' nbgrader metadata; times and memory were measured by `python -m igx_lite "
        f"bench notebooks` on {p['machine']['cpu']} ({p['machine']['cores']} cores), one notebook at a time, {load} "
        "(`data/course/costs.json`, where each entry names the commit and date it was measured at, and the load). "
        "The smoke run is the tests' tiny version (`IGX_SMOKE=1`); the class run is the lab's (`IGX_BUDGET=class`: "
        "notebook 01 trains 2,000 episodes, notebook 03's recorded runs 500); the full run is the default, as the "
        "notebooks are committed.", width=116, break_on_hyphens=False, break_long_words=False)
    plan_text = textwrap.fill(
        "The lab time to plan, per week and budget: what the week's notebooks' own cells take, run one after "
        "another on that machine (a student's reading and writing come on top):", width=116,
        break_on_hyphens=False, break_long_words=False)
    return text + "\n\n" + "\n".join(lines) + "\n\n" + plan_text + "\n\n" + "\n".join(plan)


def hub_rows(notebooks: str | Path = "notebooks", data: str | Path = "data", students=HUB_STUDENTS,
             hub_cores: int = HUB_CORES, lab_minutes: int = LAB_MINUTES) -> list[dict]:
    """For the class and full budgets and each class size: the core-minutes of one student's busiest week, the
    cores a hub needs for every student to run that week's notebooks within the lab, how long the longest notebook
    takes when every student starts it at once on ``hub_cores`` cores, and the memory for their kernels.

    A kernel trains on one thread (every notebook sets ``torch.set_num_threads(1)``), so a notebook's measured
    wall seconds count as that many core-seconds (an overestimate where the machine was loaded meanwhile). Cores:
    students x the week's core-seconds / the lab's seconds, rounded up (the runs spread over the lab). All at
    once: students kernels share ``hub_cores`` cores, so each runs students / hub_cores times slower, where that
    is more than 1. Memory: students x the largest sum of the kernel peaks of ``OPEN_NOTEBOOKS`` notebooks in a
    row of the schedule, in that budget."""
    rows = schedule_rows(Path(notebooks), Path(data))
    weeks = week_seconds(rows)
    out = []
    for mode in ("class", "full"):
        measured = [w for w in weeks if weeks[w][mode] is not None]
        costs = [r[mode] for r in rows if r[mode]]
        if not measured or not costs:
            continue
        busiest = max(measured, key=lambda w: weeks[w][mode])
        longest = max(costs, key=lambda c: c["seconds"])
        peaks = [r[mode]["peak_kernel_mb"] if r[mode] else 0 for r in rows]  # in the schedule's order
        per_student = max(sum(peaks[k:k + OPEN_NOTEBOOKS]) for k in range(max(1, len(peaks) - OPEN_NOTEBOOKS + 1)))
        for n in students:
            out.append({"budget": mode, "students": n, "week": busiest, "core_minutes": weeks[busiest][mode] / 60,
                        "cores": max(1, -(-int(n * weeks[busiest][mode]) // (lab_minutes * 60))),
                        "longest_at_once_s": longest["seconds"] * max(1.0, n / hub_cores),
                        "memory_gb": n * per_student / 1024, "student_mb": per_student, "peak_mb": max(peaks)})
    return out


def hub_block(notebooks: str | Path = "notebooks", data: str | Path = "data", students=HUB_STUDENTS,
              hub_cores: int = HUB_CORES, lab_minutes: int = LAB_MINUTES) -> str:
    """docs/teaching.md's computed part of "Sizing a hub": :func:`hub_rows` as a table, and how it was computed."""
    p = read_json(Path(data) / "course" / "costs.json", dict, "")["provenance"]
    lines = ["| budget | students | busiest week: core-minutes per student | cores to fit it in the lab | "
             f"longest notebook, all at once on {hub_cores} cores | memory for the kernels |", "|---|---|---|---|---|---|"]
    for r in hub_rows(notebooks, data, students, hub_cores, lab_minutes):
        lines.append(f"| {r['budget']} | {r['students']} | week {r['week']}: {r['core_minutes']:.1f} | {r['cores']} | "
                     f"{minutes(r['longest_at_once_s'])} | {r['memory_gb']:.0f} GB ({r['student_mb']} MB each) |")
    text = textwrap.fill(
        f"Computed from `data/course/costs.json` ({p['machine']['cpu']}, {p['machine']['cores']} cores) by "
        "`igx_lite.course.schedule.hub_rows` (`make readme` writes this block): a week's core-minutes per student "
        "are its notebooks' measured run times added up (a kernel trains on one thread, so a second of it is a "
        f"core-second); the cores are students x those core-seconds / the {lab_minutes}-minute lab, rounded up; "
        f"all at once, {hub_cores} cores shared by every student's kernel run each students / {hub_cores} times "
        f"slower; the memory is students x the kernel peaks of the {OPEN_NOTEBOOKS} notebooks in a row that need the "
        "most together (the one in hand and the one before it, still running).", width=116, break_on_hyphens=False, break_long_words=False)
    return text + "\n\n" + "\n".join(lines)


def write_hub_block(page: str | Path = "docs/teaching.md", notebooks: str | Path = "notebooks",
                    data: str | Path = "data") -> str:
    """Rewrite the computed block of ``page`` (between HUB_START and HUB_END); returns what it wrote."""
    return _write_block(Path(page), HUB_START, HUB_END, hub_block(notebooks, data))


def _write_block(page: Path, start: str, end: str, block: str) -> str:
    text = page.read_text()
    if start not in text or end not in text:
        raise ValueError(f"{page} has no block {start} ... {end}")
    head, rest = text.split(start, 1)
    page.write_text(f"{head}{start}\n{block}\n{end}{rest.split(end, 1)[1]}")
    return block


def write_course_block(page: str | Path = "docs/course.md", notebooks: str | Path = "notebooks",
                       data: str | Path = "data") -> str:
    """Rewrite the computed block of ``page`` (between README_START and README_END); returns what it wrote."""
    return _write_block(Path(page), README_START, README_END, course_block(notebooks, data))
