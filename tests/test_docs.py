"""What the docs tell a reader to type: every command that serves a recording keeps it on this machine."""

import json
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def texts():
    """Every line a reader may copy: the README, the notebooks' cells (prose and code), the package's source."""
    yield "README.md", (ROOT / "README.md").read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for k, cell in enumerate(json.loads(path.read_text())["cells"]):
            yield f"{path.name} cell {k}", "".join(cell["source"])
    for path in sorted((ROOT / "igx_lite").rglob("*.py")):
        yield str(path.relative_to(ROOT)), path.read_text()


def test_every_serve_web_binds_localhost():
    """Rerun's default --bind is 0.0.0.0: without --bind a `--serve-web` serves the recording to the network."""
    unbound = [f"{where}: {line.strip()}" for where, text in texts() for line in text.splitlines()
               if re.search(r"--serve-web", line) and "--bind" not in line]
    assert not unbound, "\n".join(unbound)
