"""What the docs tell a reader to type: every command that serves a recording keeps it on this machine."""

import json
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def texts():
    """Every line a reader may copy: the README and its pages, the notebooks' cells (prose and code), the
    package's source."""
    for path in pages():
        yield str(path.relative_to(ROOT)), path.read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for k, cell in enumerate(json.loads(path.read_text())["cells"]):
            yield f"{path.name} cell {k}", "".join(cell["source"])
    for path in sorted((ROOT / "igx_lite").rglob("*.py")):
        yield str(path.relative_to(ROOT)), path.read_text()


def pages() -> list[Path]:
    """The README and the pages of docs/ it links to."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_readmes_first_screen_leads_into_the_course():
    """Within its first 60 lines: what the kit is, the two set-up commands, where to start, the course table."""
    first = "\n".join((ROOT / "README.md").read_text().splitlines()[:60])
    for wanted in ("make reproduce", "make test", "make lab", "00_the_game", "## The course", "| `09_experiment6`"):
        assert wanted in first, f"the README's first 60 lines lack {wanted!r}"
    commands = re.findall(r"^make (\w+)", first, flags=re.M)
    assert commands[:2] == ["reproduce", "test"], commands


def test_every_page_the_readme_links_exists_and_every_page_is_linked():
    readme = (ROOT / "README.md").read_text()
    linked = set(re.findall(r"\]\((docs/[\w./-]+\.md)\)", readme))
    assert linked == {str(p.relative_to(ROOT)) for p in pages()[1:]}, linked
    for path in pages():  # and every link between the pages resolves
        for target in re.findall(r"\]\(([\w./-]+\.md)(?:#[\w-]+)?\)", path.read_text()):
            assert (path.parent / target).exists(), f"{path.name} links to {target}, which does not exist"


def test_no_line_of_the_readme_or_its_pages_is_longer_than_120_characters_tables_aside():
    long = [f"{path.name}:{k + 1} ({len(line)})" for path in pages()
            for k, line in enumerate(path.read_text().splitlines()) if len(line) > 120 and not line.startswith("|")]
    assert not long, "lines over 120 characters: " + ", ".join(long)


def test_every_serve_web_binds_localhost():
    """Rerun's default --bind is 0.0.0.0: without --bind a `--serve-web` serves the recording to the network."""
    unbound = [f"{where}: {line.strip()}" for where, text in texts() for line in text.splitlines()
               if re.search(r"--serve-web", line) and "--bind" not in line]
    assert not unbound, "\n".join(unbound)


def test_the_notebooks_runs_go_to_igx_runs_or_the_ignored_runs_folder_never_a_tracked_one(tmp_path, monkeypatch):
    from igx_lite.checkpoint import FileError
    from igx_lite.lab.files import RUNS_VARIABLE, runs_folder, shown

    monkeypatch.delenv(RUNS_VARIABLE, raising=False)
    assert runs_folder() == ROOT / "runs" and shown(runs_folder()) == Path("runs")
    monkeypatch.setenv(RUNS_VARIABLE, str(tmp_path / "mine"))
    assert runs_folder() == (tmp_path / "mine").resolve() and shown(runs_folder()) == (tmp_path / "mine").resolve()
    for tracked in ("data", "notebooks", "."):
        monkeypatch.setenv(RUNS_VARIABLE, str(ROOT / tracked))
        try:
            runs_folder()
        except FileError as err:
            assert "lies inside the repository's tracked files" in str(err)
        else:
            raise AssertionError(f"IGX_RUNS={ROOT / tracked} was accepted")
    ignored = subprocess.run(["git", "check-ignore", "-q", "runs/x.rrd"], cwd=ROOT)
    assert ignored.returncode == 0, "runs/ is not ignored by git"


def test_no_notebook_writes_under_the_repository_but_through_runs_folder():
    """Every path a notebook writes a run or a recording to comes from runs_folder() (IGX_RUNS), not ROOT / "runs"."""
    for where, text in texts():
        if where.endswith(".ipynb") or ".ipynb cell" in where:
            assert 'ROOT / "runs"' not in text, where
