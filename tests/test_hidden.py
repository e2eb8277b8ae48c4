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


def test_every_exercise_of_notebooks_00_to_03_has_a_hidden_check():
    assert {(p.stem, g) for p, g in RECHECKED} == {
        ("00_the_game", "boundary_penalties"), ("00_the_game", "observe_agent"),
        ("01_maddpg", "critic_target_and_loss"), ("01_maddpg", "actor_loss"),
        ("02_curiosity", "intrinsic_reward"), ("02_curiosity", "icm_loss"),
        ("03_go_explore", "selection_weights"), ("03_go_explore", "explore_phase")}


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
