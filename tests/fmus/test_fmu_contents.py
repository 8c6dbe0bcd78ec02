"""Each built Python FMU carries the packages of ours its code runs, and no other.

Truth: the closure of the shell module's imports, read with ``ast`` (imports inside functions
included: the FMU runs those too) from the shell through every module of ours it reaches, gives
the packages the FMU needs; the built ``.fmu`` (a zip) is listed for the packages it carries
under its vendored package (``resources/robocosim_<model>_<hash>/``). The two must be equal, and
equal to the ``PACKAGES`` the shell declares for the build. The catalog and Python packages of
the host (numpy, CasADi) are not ours and are not counted.
"""

from __future__ import annotations

import ast
import zipfile
from pathlib import Path

import pytest

from fmus import build

ROOT = Path(__file__).resolve().parents[2]
OURS = ("plant", "controllers", "calibration", "fmus", "cosim")


def module_file(name: str) -> Path | None:
    """The file of module ``name`` of ours (``a.b`` -> ``a/b.py`` or ``a/b/__init__.py``)."""
    base = ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def imports_of(path: Path) -> set[str]:
    """The modules of ours that ``path`` imports (``from a.b import c``: ``a.b.c`` when that is
    a module, else ``a.b``), wherever the import stands."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names = [
                f"{node.module}.{a.name}" if module_file(f"{node.module}.{a.name}") else node.module
                for a in node.names
            ]
        else:
            continue
        found |= {n for n in names if n.partition(".")[0] in OURS}
    return found


def needed_packages(shell: Path) -> set[str]:
    """The packages of ours reached from ``shell`` through imports (its own included)."""
    seen: set[Path] = set()
    todo = [shell]
    packages = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        packages.add(path.relative_to(ROOT).parts[0])
        for name in imports_of(path):
            parts = name.split(".")
            for k in range(1, len(parts) + 1):  # importing a.b.c runs a, a.b and a.b.c
                file = module_file(".".join(parts[:k]))
                if file is not None:
                    todo.append(file)
    return packages


def carried_packages(fmu: Path) -> set[str]:
    """The packages of ours under the FMU's vendored package."""
    with zipfile.ZipFile(fmu) as z:
        parts = [n.split("/") for n in z.namelist()]
    return {
        p[2] for p in parts
        if len(p) > 3 and p[0] == "resources" and p[1].startswith("robocosim_") and p[2] in OURS
    }


def test_the_closure_follows_imports_inside_functions(tmp_path, monkeypatch):
    shell = ROOT / "fmus" / "disturbance_fmu.py"
    assert {"plant", "controllers", "fmus"} <= needed_packages(shell)
    assert "cosim" not in needed_packages(shell) and "calibration" not in needed_packages(shell)


SHELLS, _ = build.available_shells()


@pytest.mark.parametrize("name", sorted(SHELLS))
def test_each_fmu_carries_the_packages_its_code_runs(name, built_fmus):
    info = SHELLS[name]
    needed = needed_packages(info.script)
    assert set(info.packages) == needed, f"{name}: PACKAGES {info.packages}, imports {needed}"
    assert carried_packages(built_fmus[name]) == needed, name
