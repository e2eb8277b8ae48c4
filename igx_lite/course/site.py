"""The course as a static website (``make site``): the committed notebooks with their stored outputs, figures
included, and the course's pages (``docs/``, the schedule first), built by Sphinx with MyST-NB and the Furo theme.

It is built and read offline: nothing is executed (the notebooks' stored outputs are shown as they are), MathJax
comes from the ``sphinx-mathjax-offline`` package instead of a CDN, and the theme ships its own assets.
Solutions are left out: each notebook is shown as a reader's edition, the instructor edition with every solution
replaced by the student edition's stub (``raise NotImplementedError``), every written answer's model answer and
rubric replaced by a line saying where it is answered, the hidden tests and the checks' outputs removed. A
recording is named in the notebooks with the command that opens it (``python -m igx_lite view ...``); the
viewer itself is not embedded.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import nbformat

from igx_lite.course.editions import STUB, is_check_cell, without_solutions_only
from igx_lite.lab.files import repository_root

INDEX = "course.md"
"""The page of ``docs/`` the site opens on: the schedule."""
ANSWERED = ("*Answered in the lab, in the student edition's answer cell; the instructor edition holds a model "
            "answer and a rubric.*")

CONF = r'''project = "igx_lite: the course"
extensions = ["myst_nb", "sphinx-mathjax-offline"]
html_theme = "furo"
html_title = "igx_lite: the course"
nb_execution_mode = "off"  # the notebooks' stored outputs, as committed
myst_enable_extensions = ["dollarmath", "amsmath"]
exclude_patterns = ["_build"]
html_static_path = []
html_show_sourcelink = False
html_copy_source = False
suppress_warnings = ["myst.header", "mystnb.unknown_mime_type", "misc.highlighting_failure"]


def setup(app):
    """Display math with a \\tag is given to MathJax as an equation* of its own: Sphinx would wrap it in a split
    environment, where AMS math allows no tag."""
    from docutils import nodes
    from sphinx.transforms import SphinxTransform

    class TaggedMath(SphinxTransform):
        default_priority = 500

        def apply(self):
            for node in self.document.findall(nodes.math_block):
                if "\\tag" in node.astext() and not node.get("nowrap"):
                    text = node.astext()
                    node.children = [nodes.Text("\\begin{equation*}" + text + "\\end{equation*}")]
                    node["nowrap"] = True

    app.add_transform(TaggedMath)
'''


def readers_edition(notebook: Path) -> nbformat.NotebookNode:
    """``notebook`` (the instructor edition) with its solutions, model answers and hidden tests left out by nbgrader's
    own preprocessors (those ``generate_assignment`` runs), its checks' outputs cleared, every other cell and stored
    output as committed."""
    from nbgrader.preprocessors import ClearHiddenTests, ClearSolutions

    nb = nbformat.read(notebook, as_version=4)
    nb, _ = ClearSolutions(code_stub={"python": STUB}, text_stub=ANSWERED).preprocess(nb, {})
    nb, _ = ClearHiddenTests().preprocess(nb, {})
    nb = without_solutions_only(nb)
    for cell in nb.cells:
        if cell.cell_type == "code" and (cell.metadata.get("nbgrader", {}).get("solution") or is_check_cell(cell)):
            cell.outputs = []  # a check's output says whose solution it checked
    return nb


def site_sources(out: Path, notebooks: Path, docs: Path) -> list[Path]:
    """Write the site's Sphinx sources into ``out``: its configuration, the reader's edition of every notebook,
    every page of ``docs/``, and an index (the schedule) whose table of contents lists them."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "conf.py").write_text(CONF)
    written = []
    names = sorted(p for p in notebooks.glob("*.ipynb"))
    for path in names:
        nbformat.write(readers_edition(path), out / path.name)
        written.append(out / path.name)
    pages = sorted(p for p in docs.glob("*.md") if p.name != INDEX)
    for page in pages:  # a link to the schedule goes to the index, which holds it
        (out / page.name).write_text(page.read_text().replace(f"]({INDEX})", "](index.md)"))
        written.append(out / page.name)
    index = (docs / INDEX).read_text()
    toc = ["", "```{toctree}", ":caption: Notebooks", ":maxdepth: 1", "", *[p.stem for p in names], "```", "",
           "```{toctree}", ":caption: Pages", ":maxdepth: 1", "", *[p.stem for p in pages], "```", ""]
    (out / "index.md").write_text(index.rstrip() + "\n" + "\n".join(toc))
    written.append(out / "index.md")
    return written


def build_site(out: str | Path = "site", notebooks: str | Path | None = None, docs: str | Path | None = None,
               quiet: bool = True) -> Path:
    """Build the course's website into ``out`` (``out/index.html`` opens it); returns that page. Sphinx's warnings
    fail the build (a missing figure, a broken cross-reference)."""
    root = repository_root()
    notebooks = Path(notebooks or root / "notebooks")
    docs = Path(docs or root / "docs")
    out = Path(out).resolve()
    with tempfile.TemporaryDirectory(prefix="igx_site_") as scratch:
        source = Path(scratch) / "source"
        site_sources(source, notebooks, docs)
        command = [sys.executable, "-m", "sphinx", "-b", "html", "-W", "--keep-going", "-E", "-j", "1",
                   *(["-q"] if quiet else []), str(source), str(out), "-d", str(Path(scratch) / "doctrees")]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"sphinx-build failed ({done.returncode}):\n{done.stdout[-4000:]}{done.stderr[-4000:]}")
    return out / "index.html"
