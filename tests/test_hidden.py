"""The hidden checks (igx_lite.course.hidden): every exercise of the instructor edition passes its own in a fresh
namespace on configurations drawn from several seeds, the configurations differ from the visible checks', and
outside a grading the notebook's recheck only says when it runs."""

import nbformat
import pytest

from igx_lite.course import editions
from igx_lite.course.hidden import SEED_VARIABLE, hidden_configs, recheck, run_cell

def rechecked() -> list[tuple]:
    """(notebook, grade_id) of every exercise whose check cell holds a hidden recheck."""
    found = []
    for path in editions.exercise_notebooks():
        sources = "\n".join(c.source for c in nbformat.read(path, as_version=4).cells if editions.is_check_cell(c))
        for cell in editions.solution_cells(path):
            grade_id = cell.metadata["nbgrader"]["grade_id"]
            if f'recheck("{path.stem}", "{grade_id}")' in sources:
                found.append((path, grade_id))
    return found


RECHECKED = rechecked()


def test_every_exercise_has_a_hidden_check_and_every_notebook_00_to_08_two_exercises():
    every = {(p.stem, c.metadata["nbgrader"]["grade_id"]) for p in editions.exercise_notebooks()
             for c in editions.solution_cells(p)}
    assert {(p.stem, g) for p, g in RECHECKED} == every
    by_notebook = {stem: sum(s == stem for s, _ in every) for stem, _ in every}
    assert sorted(by_notebook) == [p.stem for p in sorted(editions.notebooks_folder().glob("0[0-8]_*.ipynb"))]
    assert min(by_notebook.values()) >= 2, by_notebook


@pytest.mark.parametrize("seed", [3, 2026])
@pytest.mark.parametrize("notebook, grade_id", RECHECKED, ids=lambda x: getattr(x, "stem", x))
def test_the_instructor_solution_passes_its_hidden_check(notebook, grade_id, seed, monkeypatch):
    monkeypatch.setenv(SEED_VARIABLE, str(seed))
    assert run_cell(notebook, grade_id) == (f"{grade_id}: the hidden check passed too (configurations drawn at "
                                            f"grading: {seed})")


def test_the_drawn_configurations_are_none_of_the_visible_ones():
    from igx_lite.course.exercise_tools import BATCH, SECOND_BATCH, SECOND_ICM_LOSS
    from igx_lite.course.game_exercises import SECOND_GAME

    for seed in range(20):
        config = hidden_configs(seed)
        assert config["batch"] not in (BATCH, SECOND_BATCH) and config["game"] != SECOND_GAME
        assert config["icm_loss"].beta not in (0.2, SECOND_ICM_LOSS.beta)


def test_outside_a_grading_the_recheck_only_says_when_it_runs(monkeypatch, capsys, tmp_path):
    monkeypatch.delenv(SEED_VARIABLE, raising=False)
    monkeypatch.chdir(tmp_path)  # no submission here: a grading would fail, this must not look
    recheck("01_maddpg", "actor_loss")
    assert "runs when the notebook is graded" in capsys.readouterr().out


def _submission(tmp_path, grade_id: str, source: str):
    cell = nbformat.v4.new_code_cell(source)
    cell.metadata["nbgrader"] = {"grade_id": grade_id, "solution": True, "grade": False}
    path = tmp_path / "04_experiment1.ipynb"
    nbformat.write(nbformat.v4.new_notebook(cells=[cell]), path)
    return path


@pytest.mark.parametrize("source, message", [
    ("from igx_lite.experiments.statistics import t_interval as mine\n"  # an alias made before the check
     "def t_interval(values, confidence):\n    return mine(values, confidence)\n",
     "it calls igx_lite.experiments.statistics.t_interval"),
    ("from igx_lite.experiments import statistics\n"  # the kit's answer replaced: the checker changed
     "statistics.t_interval = lambda values, confidence: (0.0, 0.0)\n"
     "def t_interval(values, confidence):\n    return (0.0, 0.0)\n", "changes the checker's modules"),
    ("from igx_lite.experiments import statistics\n"  # the same, through the function's code
     "statistics.t_interval.__code__ = (lambda values, confidence=0.95: (0.0, 0.0)).__code__\n"
     "def t_interval(values, confidence):\n    return (0.0, 0.0)\n", "changes the checker's modules"),
    ("import numpy as np\nfrom scipy import stats\n"  # 5 seeds written in: right on the visible groups only
     "def t_interval(values, confidence):\n    x = np.asarray(values, float)\n"
     "    h = stats.t.ppf((1 + confidence) / 2, 4) * x.std(ddof=1) / np.sqrt(len(x))\n"
     "    return x.mean() - h, x.mean() + h\n", "t_interval: wrong value for drawn group"),
])
def test_a_reading_exercise_cannot_pass_its_hidden_check_through_the_kit(tmp_path, monkeypatch, source, message):
    monkeypatch.setenv(SEED_VARIABLE, "11")
    path = _submission(tmp_path, "t_interval", source)
    with pytest.raises(AssertionError, match=message):
        run_cell(path, "t_interval")
