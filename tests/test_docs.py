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


def test_two_users_of_one_shared_checkout_write_their_runs_into_folders_of_their_own(tmp_path):
    """A checkout owned by someone else (a class's copy on a hub): each user's notebook runs go to a folder in
    that user's own home, never into the checkout, and neither sees the other's (two processes, two homes)."""
    import os
    import sys

    course = tmp_path / "course"
    (course / "data").mkdir(parents=True)
    (course / "igx_lite").symlink_to(ROOT / "igx_lite")  # the kit's code, as a checkout holds it
    (course / "pyproject.toml").write_text("[project]\nname = 'igx_lite'\n")
    owner = os.getuid() + 1  # someone else (as root, chown works; otherwise the checkout is made read-only)
    try:
        os.chown(course, owner, -1)
    except PermissionError:
        course.chmod(0o555)
    script = ("from igx_lite.lab.files import runs_folder\n"
              "folder = runs_folder(); folder.mkdir(parents=True, exist_ok=True)\n"
              "(folder / 'mine.txt').write_text('mine')\n"
              "print(folder, sorted(p.name for p in folder.iterdir()))\n")
    seen = []
    for user in ("ada", "bo"):
        home = tmp_path / user
        home.mkdir()
        env = {k: v for k, v in os.environ.items() if k not in ("IGX_RUNS", "XDG_DATA_HOME", "IGX_ROOT")}
        done = subprocess.run([sys.executable, "-c", script], cwd=course, capture_output=True, text=True,
                              env={**env, "HOME": str(home)})
        assert done.returncode == 0, done.stderr
        folder, listed = done.stdout.split(" ", 1)
        assert Path(folder).is_relative_to(home) and listed.strip() == "['mine.txt']", done.stdout
        seen.append(folder)
    assert seen[0] != seen[1] and sorted(p.name for p in course.iterdir()) == ["data", "igx_lite", "pyproject.toml"]
    course.chmod(0o755)


def test_a_shallow_clone_holds_the_course_and_trains_and_tabulates_from_its_own_commit(tmp_path):
    """docs/reproducing.md's lean copy: `git clone --depth 1` (no history of data/) runs a sweep, and its runs
    name the clone's commit."""
    import os
    import sys

    clone = tmp_path / "course"
    subprocess.run(["git", "clone", "-q", "--depth", "1", f"file://{ROOT}", str(clone)], check=True)
    assert subprocess.run(["git", "rev-list", "--count", "HEAD"], cwd=clone, capture_output=True, text=True,
                          check=True).stdout.strip() == "1"
    assert (clone / "notebooks" / "00_the_game.ipynb").exists() and (clone / "data" / "exp4" / "results.json").exists()
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=clone, capture_output=True, text=True, check=True).stdout.strip()
    env = {**os.environ, "PYTHONPATH": str(clone)}  # the clone's own code, not this checkout's
    done = subprocess.run([sys.executable, "-m", "igx_lite", "reproduce", "exp2", "--smoke", "--seeds", "1", "--out",
                           str(tmp_path / "out"), "--workers", "1"], cwd=clone, env=env, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = next((tmp_path / "out").rglob("summary.json"))
    assert json.loads(summary.read_text())["provenance"]["commit"] == head


def main_job_commands(root: Path) -> list[list[str]]:
    """The commands of the Makefile's ``reproduce`` target, as argument lists after ``python``. While
    experiment 6's sweep is not complete in ``root``, its first command names every target but exp6 (the full
    main job would train exp6's missing runs for hours)."""
    lines = (root / "Makefile").read_text().split("\nreproduce:", 1)[1].split("\n\n", 1)[0].splitlines()[1:]
    commands = [line.strip().removeprefix("$(BIN)/python").split() for line in lines]
    assert commands and all(c[:3] == ["-m", "igx_lite", "reproduce"] for c in commands), commands
    if not (root / "data" / "exp6" / "results.json").exists():
        commands[0] = commands[0] + ["baseline", "exp1", "exp2", "exp3", "recording", "exp4", "exp5"]
    return commands


def test_the_main_job_on_a_complete_clone_changes_no_tracked_file(tmp_path):
    """The main job's outputs are rewritten only when what they are computed from changed: on a clone whose
    data/ holds every run, `make reproduce`'s commands leave `git status` clean (tables keep the provenance of
    the runs they summarise, figures their bytes, recordings their stamps)."""
    import os
    import sys

    clone = tmp_path / "course"
    subprocess.run(["git", "clone", "-q", "--depth", "1", f"file://{ROOT}", str(clone)], check=True)
    env = {**os.environ, "PYTHONPATH": str(clone), "HOME": str(tmp_path / "home")}
    for command in main_job_commands(clone):
        done = subprocess.run([sys.executable, *command, "--workers", "1"], cwd=clone, env=env, capture_output=True,
                              text=True, timeout=900)
        assert done.returncode == 0, done.stderr[-2000:]
    status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=clone, capture_output=True,
                            text=True, check=True).stdout
    assert status == "", f"the main job changed tracked files or left new ones:\n{status}"


def test_the_main_job_runs_from_a_read_only_checkout_into_a_folder_of_the_users_own(tmp_path):
    """From a checkout this user cannot write (mounted read-only by bubblewrap, as a hub's shared copy is), the
    main job says where it writes instead, a copy of data/ in the user's own folder, trains nothing again and
    changes nothing in the checkout."""
    import os
    import sys

    from conftest import needs_sandbox

    needs_sandbox("to mount the checkout read-only")
    clone, home = tmp_path / "course", tmp_path / "home"
    subprocess.run(["git", "clone", "-q", "--depth", "1", f"file://{ROOT}", str(clone)], check=True)
    env = {**os.environ, "PYTHONPATH": str(clone), "HOME": str(home), "XDG_DATA_HOME": str(home / "share")}
    read_only = ["bwrap", "--dev-bind", "/", "/", "--ro-bind", str(clone), str(clone), "--chdir", str(clone)]
    done = subprocess.run([*read_only, sys.executable, "-m", "igx_lite", "reproduce", "baseline"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    copy = home / "share" / "igx_lite" / "data"
    assert f"is not this user's to write: reproduce writes into {copy}" in done.stdout
    assert (copy / "baseline" / "random_play.json").read_bytes() == (clone / "data" / "baseline" / "random_play.json").read_bytes()
    status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=clone, capture_output=True,
                            text=True, check=True).stdout
    assert status == ""
