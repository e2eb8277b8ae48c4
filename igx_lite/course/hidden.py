"""The hidden checks nbgrader runs when it grades: each exercise again, in a fresh process, on configurations drawn
at grading time (``python -m igx_lite grade``).

A check cell of the instructor edition ends with nbgrader's hidden tests::

    ### BEGIN HIDDEN TESTS
    from igx_lite.course.hidden import recheck
    recheck("01_maddpg", "critic_target_and_loss")
    ### END HIDDEN TESTS

``generate_assignment`` leaves them out of the student edition, and ``autograde`` puts them back. There
:func:`recheck` reads the exercise cell from the submitted notebook (not from the kernel, where a submission may
have changed anything) and runs it in a new Python process, with nothing of the student's earlier cells and the
checker's modules as they ship. An exercise that uses an earlier one (the exploration phase calls the selection
weights) gets the earlier one's reference, so one mistake costs one exercise. The configurations (discount, logit
penalty, eta, selection power, phase length, batch size) are drawn from ``IGX_HIDDEN_SEED``, which the grader
sets at random for each grading, so no file holds them. A cell that changes the checker's modules fails.

Exercises rechecked here: every one. Those of notebooks 00-03 (the game and the method) on drawn configurations
(for notebook 00, other prey positions and another game: counts of predators and landmarks, a view radius); those
of notebooks 04-08 (numbers read from the committed runs) on drawn data: groups of other sizes and spreads, other
levels, budgets, summaries with other numbers of predators (:data:`igx_lite.course.reading.DRAWN`).
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from pathlib import Path

from igx_lite.course.exercise_tools import CheckFailed

TIMEOUT = 300
"""Seconds one hidden recheck may take (the exploration phase's, the longest, takes a few on 2 cores)."""
SEED_VARIABLE = "IGX_HIDDEN_SEED"
DEPENDS = {"explore_phase": ("selection_weights",)}
"""Exercises that call an earlier exercise's function: it is the reference's in the recheck."""


def recheck(notebook: str, grade_id: str) -> None:
    """Recheck exercise ``grade_id`` of ``notebook`` (its stem) from the submitted file in the working folder, in a
    new process; raise :class:`CheckFailed` with its message if it fails there. Outside a grading (``IGX_HIDDEN_SEED``
    unset: the instructor edition read or tested) it only says when it runs."""
    if SEED_VARIABLE not in os.environ:
        print(f"{grade_id}: its hidden check runs when the notebook is graded (python -m igx_lite grade)")
        return
    path = Path.cwd() / f"{notebook}.ipynb"
    if not path.exists():
        raise CheckFailed(f"hidden check of {grade_id}: {path.name} is not in the grading folder")
    try:
        done = subprocess.run([sys.executable, "-m", "igx_lite.course.hidden", str(path), grade_id],
                              capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        raise CheckFailed(f"hidden check of {grade_id}: it took longer than {TIMEOUT} s") from None
    if done.returncode != 0:
        lines = (done.stdout + done.stderr).strip().splitlines()
        raise CheckFailed(f"hidden check (another configuration, a fresh process): {lines[-1] if lines else done.returncode}")
    print(done.stdout.strip())


def hidden_configs(seed: int) -> dict:
    """The configurations of the hidden rechecks, drawn from ``seed``: values no default and no visible check uses
    (prey positions, a game, a batch size, and the method's configurations)."""
    import numpy as np

    from igx_lite.goexplore import GoExploreConfig
    from igx_lite.icm import ICMConfig
    from igx_lite.maddpg import MADDPGConfig

    rng = np.random.default_rng([seed, 7])
    from igx_lite.env import GameConfig

    return {
        "positions": rng.uniform(-4.0, 4.0, (int(rng.integers(20, 80)), 2)),
        "game": GameConfig(n_predators=int(rng.integers(2, 5)), n_landmarks=int(rng.integers(1, 5)),
                           view_radius=float(rng.uniform(0.3, 1.2))),
        "batch": int(rng.integers(5, 15)),
        "maddpg": MADDPGConfig(gamma=float(rng.uniform(0.5, 0.75)), actor_logit_reg=float(rng.uniform(5e-3, 2e-2))),
        "icm": ICMConfig(eta=float(rng.uniform(0.5, 3.0))),
        "icm_loss": ICMConfig(beta=float(rng.uniform(0.05, 0.5))),
        "goexplore": GoExploreConfig(explore_steps=int(rng.integers(3, 6)), selection_power=float(rng.uniform(1.5, 3.0))),
    }


def run_cell(path: Path, grade_id: str) -> str:
    """The recheck itself, in this (fresh) process: the exercise cell run alone, then its checks on the hidden
    configurations; returns the line that says it passed, raises CheckFailed otherwise."""
    import nbformat

    from igx_lite.course import exercise_tools, exercises, game_exercises, reading
    from igx_lite.course.editions import defined_functions, instructor_solutions, notebooks_folder
    from igx_lite.course.exercise_tools import goexplore_fixture, icm_fixture, maddpg_fixture

    cells = [c for c in nbformat.read(path, as_version=4).cells
             if c.metadata.get("nbgrader", {}).get("grade_id") == grade_id and c.metadata["nbgrader"].get("solution")]
    if len(cells) != 1:
        raise CheckFailed(f"{grade_id}: the exercise cell is missing from the submission (or there are several)")
    seed = int(os.environ.get(SEED_VARIABLE, "0"))
    config = hidden_configs(seed)
    references = instructor_solutions()
    namespace = {"__name__": f"submission_{grade_id}"}
    for name in DEPENDS.get(grade_id, ()):
        namespace[name] = getattr(references, name)
    from igx_lite import evaluate
    from igx_lite.experiments import exp4_report, statistics

    checkers = (exercises, exercise_tools, game_exercises, reading, statistics, exp4_report, evaluate)

    def snapshot() -> dict:  # every name of the checkers' modules, and every function's code
        return {m.__name__: {k: (v, getattr(v, "__code__", None)) for k, v in vars(m).items()} for m in checkers}

    before = snapshot()
    exec(compile(cells[0].source, f"<{path.name}: {grade_id}>", "exec"), namespace)
    for name in DEPENDS.get(grade_id, ()):
        namespace[name] = getattr(references, name)  # the reference, even if the cell redefined it
    if snapshot() != before:
        raise CheckFailed(f"{grade_id}: the exercise cell changes the checker's modules; write only the exercise")
    b, m = config["batch"], config["maddpg"]
    runs = {
        "boundary_penalties": [(game_exercises._boundary_penalties, "boundary_penalties", lambda: config["positions"])],
        "observe_agent": [(game_exercises._observe_agent, "observe_agent", lambda: config["game"])],
        "critic_target_and_loss": [(exercises._critic_target, "critic_target", lambda: maddpg_fixture(m, b)),
                                   (exercises._critic_loss, "critic_loss", lambda: maddpg_fixture(m, b))],
        "actor_loss": [(exercises._actor_loss, "actor_loss", lambda: maddpg_fixture(m, b))],
        "intrinsic_reward": [(exercises._intrinsic_reward, "intrinsic_reward", lambda: icm_fixture(config["icm"], b))],
        "icm_loss": [(exercises._icm_loss, "icm_loss", lambda: icm_fixture(config["icm_loss"], b))],
        "selection_weights": [(exercises._selection_weights, "selection_weights",
                               lambda: goexplore_fixture(config["goexplore"]))],
        "explore_phase": [(exercises._explore_phase, "explore_phase", lambda: goexplore_fixture(config["goexplore"]))],
    }
    if grade_id not in runs:  # an exercise of notebooks 04-08: each function its cell defines, on drawn data
        runs[grade_id] = [(functools.partial(reading.recheck_drawn, name), name, lambda: seed)
                          for name in defined_functions(notebooks_folder() / path.name, grade_id) if name in reading.DRAWN]
    if not runs[grade_id]:
        raise CheckFailed(f"{grade_id}: no hidden check for this exercise")
    for run, name, fixture in runs[grade_id]:
        if name not in namespace or not callable(namespace[name]):
            raise CheckFailed(f"{name}: the exercise cell does not define it")
        run(namespace[name], fixture())
    return f"{grade_id}: the hidden check passed too (configurations drawn at grading: {json.dumps(seed)})"


if __name__ == "__main__":
    try:
        print(run_cell(Path(sys.argv[1]), sys.argv[2]))
    except CheckFailed as failed:
        print(f"{failed}")
        sys.exit(1)
    except Exception as error:  # the student's cell raised: its own error, in one line
        print(f"{sys.argv[2]}: the exercise cell raised {type(error).__name__}: {error}")
        sys.exit(1)
