"""What the docs tell a user (or a Dask worker) to import exists: every module named after the
word "import" or "imports" in README.md and docs/ imports, and docs/sweeps.md names exactly the
packages the wheel installs."""

from __future__ import annotations

import importlib.util
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
IMPORTED = re.compile(r"\bimports? `([A-Za-z_][\w.]*)`")


def test_every_module_the_docs_say_to_import_exists():
    missing = []
    for page in PAGES:
        for name in IMPORTED.findall(page.read_text(encoding="utf-8")):
            if importlib.util.find_spec(name.split(".")[0]) is None:
                missing.append(f"{page.relative_to(ROOT)}: {name}")
    assert missing == []


def test_the_sweep_docs_name_the_installed_packages():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    include = config["tool"]["setuptools"]["packages"]["find"]["include"]
    packages = {p.rstrip("*") for p in include}
    text = (ROOT / "docs" / "sweeps.md").read_text(encoding="utf-8")
    said = re.search(r"it installs the packages ((?:`\w+`,?\s+(?:and\s+)?)+)", text)
    assert said, "docs/sweeps.md says which packages a worker imports"
    assert set(re.findall(r"`(\w+)`", said.group(1))) == packages
