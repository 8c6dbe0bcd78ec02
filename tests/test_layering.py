"""The packages import in one direction only: plant <- controllers, calibration <- fmus <- cosim.

Inside ``cosim`` the rooms do the same: common <- fmi <- config <- engine <- results <- the
command line on top (``cosim/*.py``, ``cosim/sweep/``); a room imports only rooms below it, and
the modules of one room import each other without a circle, as do the modules of every other
package.

Every ``import`` and ``from ... import`` of every Python file outside ``tests/`` is read with
``ast`` (imports inside functions included), so a lazy import against the layering fails too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = ("plant", "controllers", "calibration", "fmus", "cosim")

#: Package -> the packages of ours it may import (itself always).
ALLOWED = {
    "plant": set(),
    "controllers": {"plant"},
    "calibration": {"plant"},
    "fmus": {"plant", "controllers", "calibration"},
    "cosim": {"plant", "controllers", "calibration", "fmus"},
}


def imported_packages(path: Path) -> list[tuple[int, str]]:
    """(line, top-level package of ours) for every import in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: stays inside the package
                continue
            names = [node.module or ""]
        else:
            continue
        for name in names:
            top = name.partition(".")[0]
            if top in OURS:
                out.append((node.lineno, top))
    return out


def violations(package: str) -> list[str]:
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for line, top in imported_packages(path):
            if top != package and top not in ALLOWED[package]:
                found.append(f"{path.relative_to(ROOT)}:{line} imports {top}")
    return found


@pytest.mark.parametrize("package", OURS)
def test_no_import_against_the_layering(package):
    assert violations(package) == []


def test_the_check_sees_a_wrong_import(tmp_path):
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from cosim.engine.master import run\n    import plant.robot\n")
    assert imported_packages(bad) == [(2, "cosim"), (3, "plant")]


# ---- the rooms of cosim ------------------------------------------------------------------------
#: cosim's rooms, bottom first; the last one (``""``) is the top: cosim/*.py and cosim/sweep/.
ROOMS = ("common", "fmi", "config", "engine", "results", "")


def module_name(path: Path) -> str:
    """``cosim/engine/kernel.py`` -> ``cosim.engine.kernel``; a package's ``__init__`` -> the
    package."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def existing_module(name: str) -> str | None:
    """``name`` if it is a module or package of the repository, else None."""
    base = ROOT.joinpath(*name.split("."))
    if base.with_suffix(".py").is_file() or (base / "__init__.py").is_file():
        return name
    return None


def imported_modules(path: Path, package: str) -> list[tuple[int, str]]:
    """(line, module of ``package``) for every import of ``path``: ``from a.b import c`` is
    module ``a.b.c`` when that is a module (a submodule imported by name), else ``a.b``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            names = [
                existing_module(f"{node.module}.{alias.name}") or node.module
                for alias in node.names
            ]
        else:
            continue
        out += [(node.lineno, n) for n in names if n.partition(".")[0] == package]
    return out


def room_of(module: str) -> str:
    """The room of a ``cosim`` module (``""`` for the top, and for every module of the other
    packages: each is one room)."""
    parts = module.split(".")
    return parts[1] if parts[0] == "cosim" and len(parts) > 1 and parts[1] in ROOMS else ""


def package_imports(package: str) -> dict[str, list[tuple[int, str]]]:
    """Module of ``package`` -> the modules of the same package it imports, with their lines."""
    return {
        module_name(path): imported_modules(path, package)
        for path in sorted((ROOT / package).rglob("*.py"))
    }


def cosim_imports() -> dict[str, list[tuple[int, str]]]:
    """Module of cosim -> the cosim modules it imports, with their lines."""
    return package_imports("cosim")


def room_violations(graph: dict[str, list[tuple[int, str]]]) -> list[str]:
    """Imports of a room above (or beside) the importing module's room."""
    found = []
    for module, imports in graph.items():
        rank = ROOMS.index(room_of(module))
        for line, target in imports:
            if ROOMS.index(room_of(target)) > rank:
                found.append(f"{module}:{line} imports {target} (room above)")
    return found


def circles(graph: dict[str, list[tuple[int, str]]]) -> list[list[str]]:
    """The import circles among modules of the same room (each as its modules in order)."""
    edges = {
        m: sorted({t for _, t in imports if t in graph and t != m and room_of(t) == room_of(m)})
        for m, imports in graph.items()
    }
    found, state = [], {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = "open"
        stack.append(m)
        for t in edges[m]:
            if state.get(t) == "open":
                found.append(stack[stack.index(t) :] + [t])
            elif t not in state:
                visit(t, stack)
        stack.pop()
        state[m] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [])
    return found


def test_cosim_rooms_import_only_rooms_below():
    graph = cosim_imports()
    assert {room_of(m) for m in graph} == set(ROOMS)
    assert room_violations(graph) == []


@pytest.mark.parametrize("package", OURS)
def test_no_import_circle_inside_a_package_or_a_room_of_cosim(package):
    assert circles(package_imports(package)) == []


def test_the_room_check_sees_an_upward_import_and_a_circle():
    graph = {
        "cosim.fmi.components": [(3, "cosim.engine.kernel")],
        "cosim.engine.kernel": [(5, "cosim.engine.execution")],
        "cosim.engine.execution": [(9, "cosim.engine.kernel"), (10, "cosim.fmi.components")],
    }
    assert room_violations(graph) == [
        "cosim.fmi.components:3 imports cosim.engine.kernel (room above)"
    ]
    assert circles(graph) == [
        ["cosim.engine.execution", "cosim.engine.kernel", "cosim.engine.execution"]
    ]


def test_a_lazy_import_of_a_submodule_counts(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from cosim.engine import kernel\n    from cosim import run\n")
    assert imported_modules(src, "cosim") == [(2, "cosim.engine.kernel"), (3, "cosim")]
