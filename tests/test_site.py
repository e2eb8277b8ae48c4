"""The course's website (``make site``), built from the committed notebooks and ``docs/``, opened page by page in
headless Chromium from the files themselves (no server, no network): every page renders its text and its math,
every figure loads, every internal link resolves to a page and an anchor that exist, no request leaves the machine,
and no solution or model answer is on it.

Chromium as in tests/test_web_viewer.py: skipped without it, except where ``IGX_REQUIRE_BROWSER=1`` (``.ci/run``).
"""

import json
import time
from pathlib import Path
from urllib.parse import unquote, urlparse

import nbformat
import pytest
from bs4 import BeautifulSoup

from igx_lite.course import editions
from igx_lite.course.site import ANSWERED, build_site
from igx_lite.lab.files import repository_root

from test_web_viewer import BROWSER, REQUIRED, Browser

ROOT = repository_root()
pytestmark = pytest.mark.skipif(BROWSER is None and not REQUIRED, reason="no Chromium (apt-get install chromium)")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    index = build_site(out)
    assert index == out / "index.html" and index.is_file()
    return out


def pages(site: Path) -> list[Path]:
    """The site's own pages: the index, one per notebook, one per page of docs/ (Sphinx's search and index aside)."""
    return sorted(p for p in site.glob("*.html") if p.name not in ("search.html", "genindex.html"))


def test_the_site_has_a_page_per_notebook_and_per_course_page_with_no_solution_on_it(site):
    names = {p.stem for p in pages(site)}
    assert {p.stem for p in (ROOT / "notebooks").glob("*.ipynb")} <= names
    assert {p.stem for p in (ROOT / "docs").glob("*.md")} - {"course"} <= names and "index" in names
    for page in pages(site):
        text = page.read_text()
        assert editions.BEGIN not in text and "Model answer" not in text and "HIDDEN TESTS" not in text, page.name
    for notebook in editions.exercise_notebooks():
        text = (site / f"{notebook.stem}.html").read_text()
        assert "NotImplementedError" in text and ANSWERED.strip("*")[:40] in text, notebook.name
        shown = BeautifulSoup(text, "html.parser").get_text()
        nb = nbformat.read(notebook, as_version=4)
        elsewhere = "\n".join(c.source + json.dumps(c.get("outputs", [])) for c in nb.cells
                              if not c.metadata.get("nbgrader", {}).get("solution"))  # in both editions
        for cell in editions.solution_cells(notebook):  # no line of a solution's body that only it holds
            body = cell.source.split(editions.BEGIN)[1].split(editions.END)[0]
            lines = [line.strip() for line in body.splitlines() if len(line.strip()) > 25]
            leaked = [line for line in lines if line in shown and line not in elsewhere]
            assert not leaked, (notebook.name, leaked)
            assert lines, (notebook.name, "a solution with no line to look for")


def test_every_internal_link_of_the_site_resolves_to_a_page_and_an_anchor(site):
    broken = []
    for page in pages(site):
        soup = BeautifulSoup(page.read_text(), "html.parser")
        for a in soup.find_all("a", href=True):
            url = urlparse(a["href"])
            if url.scheme or a["href"].startswith("mailto:"):
                continue
            target = (page.parent / unquote(url.path)).resolve() if url.path else page
            if not target.is_file():
                broken.append(f"{page.name}: {a['href']}")
            elif url.fragment and target.suffix == ".html":
                ids = {t["id"] for t in BeautifulSoup(target.read_text(), "html.parser").find_all(id=True)}
                if unquote(url.fragment) not in ids:
                    broken.append(f"{page.name}: {a['href']} (no such anchor)")
    assert not broken, broken[:20]


def test_every_page_renders_with_its_figures_and_math_and_makes_no_request_off_the_machine(site, tmp_path):
    assert BROWSER is not None, "IGX_REQUIRE_BROWSER=1 but Chromium is missing (apt-get install chromium)"
    browser = Browser(tmp_path / "profile")
    try:
        browser.call("Network.enable")
        browser.call("Page.enable")
        for page in pages(site):
            browser.events.clear()
            browser.call("Page.navigate", url=page.as_uri())
            deadline = time.monotonic() + 60
            while browser.evaluate("document.readyState") != "complete" and time.monotonic() < deadline:
                time.sleep(0.2)
            has_math = "math notranslate" in page.read_text()
            while has_math and not browser.evaluate("document.querySelectorAll('mjx-container').length") \
                    and time.monotonic() < deadline:
                time.sleep(0.2)  # MathJax typesets after the load
            text = browser.evaluate("document.querySelector('article') ? document.querySelector('article').innerText : ''")
            assert len(text) > 200, f"{page.name}: its article shows {len(text or '')} characters"
            if has_math:
                assert browser.evaluate("document.querySelectorAll('mjx-container').length") > 0, \
                    f"{page.name}: its math was not typeset (MathJax did not load)"
                assert not browser.evaluate("document.querySelectorAll('mjx-merror').length"), f"{page.name}: math errors"
            images = browser.evaluate("[...document.images].map(i => [i.getAttribute('src'), i.complete && "
                                      "i.naturalWidth > 0])")
            assert all(ok for _, ok in images), f"{page.name}: figures that did not load: " + \
                ", ".join(src for src, ok in images if not ok)
            requests = [e["params"]["request"]["url"] for e in browser.events
                        if e.get("method") == "Network.requestWillBeSent"]
            away = [u for u in requests if not u.startswith(("file://", "data:", "blob:", "about:"))]
            assert not away, f"{page.name} asked the network for {away}"
            if page.stem in {p.stem for p in (ROOT / "notebooks").glob("*.ipynb")}:
                nb = nbformat.read(ROOT / "notebooks" / f"{page.stem}.ipynb", as_version=4)
                figures = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                              for o in c.get("outputs", []) if not editions.is_check_cell(c))
                assert len(images) >= figures, f"{page.name}: {len(images)} images for {figures} stored figures"
    finally:
        browser.close()
