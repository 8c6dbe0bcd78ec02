"""The public API is documented in numpydoc style, checked by ``numpydoc.validate``.

Public means: every module of the packages whose dotted path has no ``_``-prefixed part; in it,
the names of ``__all__`` (or, without one, the functions, including those wrapped by a decorator
such as ``functools.cache``, and classes it defines whose names do not start with ``_``); in a
public class, the methods and properties it defines whose names do not start with ``_``. A
method with no docstring of its own that overrides a documented method of a base class inherits
that documentation and is not checked again.

Checked codes: GL08 (no docstring), PR01 (a parameter not documented), PR02 (a documented
parameter that does not exist), RT01 (a function that returns a value has no Returns section),
YD01 (a generator has no Yields section). Every module with public objects also has at least
one runnable example (``>>>``; run by ``tests/test_docs_doctest.py``), unless
:data:`WITHOUT_EXAMPLES` says why it cannot have one.
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

import numpydoc.validate as numpydoc_validate
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("plant", "controllers", "calibration", "fmus", "cosim")
CODES = ("GL08", "PR01", "PR02", "RT01", "YD01")

#: Public modules without a runnable example, and why.
WITHOUT_EXAMPLES: dict[str, str] = {
    # plant / controllers
    "controllers.monolithic_plots": "draws four PNG figures of a full HRI run (over 1 s with "
    "matplotlib); tests/controllers/test_monolithic.py checks them",
}


def public_modules() -> list[str]:
    """Dotted names of the public modules of :data:`PACKAGES`."""
    names = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__main__" or any(p.startswith("_") and p != "__init__" for p in parts):
                continue
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def _inherits_documentation(cls: type, name: str) -> bool:
    member = cls.__dict__[name]
    if getattr(member, "__doc__", None):
        return False
    return any(
        getattr(getattr(base, name, None), "__doc__", None)
        for base in cls.__mro__[1:]
        if base is not object
    )


def public_objects(module_name: str) -> list[str]:
    """Dotted names of the public functions, classes and methods of one module."""
    module = importlib.import_module(module_name)
    names = getattr(module, "__all__", None)
    if names is None:
        names = [
            n
            for n, obj in vars(module).items()
            if not n.startswith("_")
            and (inspect.isfunction(inspect.unwrap(obj)) or inspect.isclass(obj))
            and getattr(obj, "__module__", None) == module_name
        ]
    found = []
    for name in names:
        obj = getattr(module, name)
        if getattr(obj, "__module__", None) != module_name:
            continue  # re-exported from elsewhere: checked where it is defined
        found.append(f"{module_name}.{name}")
        if inspect.isclass(obj):
            for member_name, member in vars(obj).items():
                if member_name.startswith("_") or not (
                    inspect.isfunction(member)
                    or isinstance(member, (property, staticmethod, classmethod))
                ):
                    continue
                if not _inherits_documentation(obj, member_name):
                    found.append(f"{module_name}.{name}.{member_name}")
    return found


MODULES = public_modules()


def test_exemptions_name_real_modules():
    assert set(MODULES) >= set(WITHOUT_EXAMPLES), sorted(set(WITHOUT_EXAMPLES) - set(MODULES))


@pytest.mark.parametrize("module_name", MODULES)
def test_numpydoc_sections(module_name):
    problems = []
    for name in public_objects(module_name):
        result = numpydoc_validate.validate(name)
        problems += [f"{name}: {code} {msg}" for code, msg in result["errors"] if code in CODES]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("module_name", MODULES)
def test_module_has_an_example(module_name):
    if module_name in WITHOUT_EXAMPLES or not public_objects(module_name):
        return
    source = inspect.getsource(importlib.import_module(module_name))
    assert ">>> " in source, f"{module_name}: no runnable example (or a reason in WITHOUT_EXAMPLES)"
