"""The Pythons the README promises: every pinned distribution admits each of them (its ``Requires-Python``), and
so does the kit's own ``pyproject.toml``. Debian 12's ``python3`` is 3.11.2, older than some releases require."""

import re
import sysconfig
import tomllib
from importlib import metadata
from pathlib import Path

from packaging.specifiers import SpecifierSet
from packaging.version import Version

ROOT = Path(__file__).resolve().parent.parent
def distributions():
    """The distributions installed in the environment's own site-packages: not the copies a package vendors, which
    join ``sys.path`` once it is imported (setuptools puts its own packaging and platformdirs there)."""
    return metadata.distributions(path=sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}))


PROMISED = ("3.11.0", "3.11.2", "3.12.0", "3.13.0")
"""The oldest release of each minor version the README names (and Debian 12's 3.11.2)."""


def test_the_readme_names_the_pythons_this_test_holds():
    first = "\n".join((ROOT / "README.md").read_text().splitlines()[:30])
    assert re.search(r"Python 3\.11, 3\.12 or 3\.13", first), "the README's first screen must state the range"


def test_every_installed_distribution_admits_every_promised_python():
    excluded = [f"{d.metadata['Name']} {d.version} (Requires-Python {d.metadata['Requires-Python']}) excludes {v}"
                for d in distributions() if d.metadata.get("Requires-Python")
                for v in PROMISED if v not in SpecifierSet(d.metadata["Requires-Python"])]
    assert not excluded, "\n".join(excluded)
    kit = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["requires-python"]
    assert all(v in SpecifierSet(kit) for v in PROMISED), kit


def test_every_pin_of_environment_txt_is_what_is_installed():
    """The check above reads what is installed: it speaks for environment.txt only if the two agree."""
    installed = {d.metadata["Name"].lower().replace("_", "-"): Version(d.version).public  # 2.13.0+cpu: 2.13.0
                 for d in distributions()}
    pins = dict(line.split("==") for line in (ROOT / "environment.txt").read_text().splitlines()
                if "==" in line and not line.startswith("#"))
    wrong = {name: (version, installed.get(name.lower().replace("_", "-"))) for name, version in pins.items()
             if installed.get(name.lower().replace("_", "-")) != version}
    assert not wrong, f"pinned (and installed): {wrong}; run `make venv`"
