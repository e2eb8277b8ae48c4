"""The notebooks as committed: what a reader who only browses them sees.

They hold the outputs of a full run (``make notebooks``): every figure drawn, no viewer widget (useless
offline, and huge), each file under 2 MB.
"""

import json
import re
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
DRAWS = re.compile(r"plt\.subplots\(|plt\.figure\(|=\s*plot_\w+\(|\bfig\b[^=\n]*=[^=]")
"""A code cell whose source matches draws a figure (``fig, ax = plt.subplots()``, ``fig = plot_exp4(...)``),
and its committed outputs hold it."""
PENDING = "not complete: no outcome is shown until every run is in"
"""What an experiment notebook's status cell prints while its sweep is running (notebooks 08 and 09)."""
WIDGETS = ("application/vnd.jupyter.widget-view+json", "application/vnd.jupyter.widget-state+json")


def code_cells(path: Path) -> list[dict]:
    return [c for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_a_committed_notebook_holds_its_figures_and_no_viewer_output(path):
    assert path.stat().st_size < 2_000_000
    cells = code_cells(path)
    pending = False  # after an experiment's status cell says its sweep is not complete, no outcome is drawn yet
    for cell in cells:
        source = "".join(cell["source"])
        kinds = {kind for output in cell.get("outputs", []) for kind in output.get("data", {})}
        assert not kinds & set(WIDGETS), f"{path.name}: a cell holds viewer or widget output:\n{source[:200]}"
        pending |= any(PENDING in "".join(o.get("text", "")) for o in cell.get("outputs", []))
        if DRAWS.search(source) and "nbval-skip" not in cell["metadata"].get("tags", []) and not pending:
            assert "image/png" in kinds, (f"{path.name}: a cell that draws a figure holds none (executed with "
                                          f"a non-inline matplotlib backend? run `make notebooks`):\n{source[:300]}")
    assert all(c.get("execution_count") for c in cells if "".join(c["source"]).strip()), f"{path.name}: not run in full"
