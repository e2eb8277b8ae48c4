"""How much a notebook trains: its budget, one of three, read from the environment by :func:`budget`, which every
notebook calls in its parameters cell (``BUDGET = budget()``) and sizes its runs by.

- ``smoke``: tiny runs that prove every cell works, in seconds; what the tests run (``IGX_SMOKE=1``, as ``make
  test`` sets it, means the same as ``IGX_BUDGET=smoke``).
- ``class``: sized for a lab, the runs long enough to show what the notebook says they show (notebook 01's
  predators learn to catch, notebook 03's policies detach), and short enough that sixty students share a 16-core
  hub in a two-hour lab (``data/course/costs.json`` holds what each notebook costs; docs/teaching.md, "Sizing a
  hub").
- ``full``: the default, what the committed notebooks were executed with (notebook 01: the paper's experiment 1,
  500 episodes). Notebooks 04-09 only read the committed runs, so their class budget is their full one.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

BUDGETS = ("smoke", "class", "full")
"""The budgets, smallest first."""


def budget(environ: Mapping[str, str] | None = None) -> str:
    """The budget that ``IGX_BUDGET`` names in ``environ`` (default: this process's environment): "smoke",
    "class" or "full". Unset or empty, it is "smoke" where ``IGX_SMOKE=1``, else "full". Raises ``ValueError``
    for any other value, and where ``IGX_SMOKE=1`` and ``IGX_BUDGET`` name different budgets."""
    environ = os.environ if environ is None else environ
    smoke = environ.get("IGX_SMOKE") == "1"
    named = environ.get("IGX_BUDGET", "").strip()
    if not named:
        return "smoke" if smoke else "full"
    if named not in BUDGETS:
        raise ValueError(f"IGX_BUDGET = {named!r} is not allowed: expected one of {', '.join(BUDGETS)} "
                         "(or leave it unset for full)")
    if smoke and named != "smoke":
        raise ValueError(f"IGX_SMOKE=1 asks for the smoke budget and IGX_BUDGET = {named!r} for another: "
                         "unset one of them")
    return named
