"""The project code a Python FMU bundles, under a package name of its own.

A pythonfmu FMU runs in the host's interpreter, which it shares with the host's own imports and
with every other Python FMU of the process. Bundled as the top-level packages ``plant``,
``controllers`` and ``fmus``, the FMU's code would meet an installed robocosim (or another
FMU's copy, possibly in a folder deleted since) under the same names, and Python imports a
name once per process: the FMU would run whichever copy came first. So the build stages the
bundled packages as sub-packages of one package named after the FMU and its build hash
(:func:`vendor_name`, e.g. ``robocosim_human_0123456789ab``), rewrites their absolute imports
of each other (:func:`rewrite_imports`) and writes a top-level entry script for pythonfmu
(:func:`entry_script`) that imports the shell class from there. Nothing else in the process
uses that name.

pythonfmu's wrapper runs the entry script's code at every instantiation (in the namespace of
the script's module, which it then releases once too often: the script takes one reference to
it each time, or the namespace would be freed while in use). The script first drops modules of
its package whose file is gone (the same FMU simulated again in one process is extracted to a
new folder, the old one deleted), so they load from the live folder.

Examples
--------
Imports of a bundled package move under the vendored name; others stay:

>>> source = '''import numpy as np
... from plant.catalog import load_robot
... import fmus.lifetime  # noqa: F401
... '''
>>> print(rewrite_imports(source, "robocosim_human_0123", ("plant", "fmus")), end="")
import numpy as np
from robocosim_human_0123.plant.catalog import load_robot
import robocosim_human_0123.fmus.lifetime; from robocosim_human_0123 import fmus  # noqa: F401
>>> vendor_name("Human", "0123456789abcdef")
'robocosim_human_0123456789ab'
"""

from __future__ import annotations

import ast

#: Characters of the build hash in the vendored package's name.
HASH_CHARS = 12


def vendor_name(model: str, build_hash: str) -> str:
    """The package an FMU's bundled code is staged under.

    Parameters
    ----------
    model : str
        The FMU's model name (``"Human"``).
    build_hash : str
        The FMU's build hash (hex, :func:`fmus.build.source_hash`).

    Returns
    -------
    str
        ``robocosim_<model in lower case>_<first HASH_CHARS characters of the hash>``.
    """
    return f"robocosim_{model.lower()}_{build_hash[:HASH_CHARS]}"


def _import_text(node: ast.Import, package: str, bundled: tuple[str, ...]) -> str:
    parts = []
    for alias in node.names:
        top = alias.name.partition(".")[0]
        if top not in bundled:
            parts.append(f"import {alias.name}" + (f" as {alias.asname}" if alias.asname else ""))
        elif alias.asname:
            parts.append(f"import {package}.{alias.name} as {alias.asname}")
        else:  # `import a.b` binds `a`: bind the vendored `a`, with `a.b` imported
            parts.append(f"import {package}.{alias.name}; from {package} import {top}")
    return "; ".join(parts)


def rewrite_imports(source: str, package: str, bundled: tuple[str, ...]) -> str:
    """``source`` with its absolute imports of the ``bundled`` packages moved under ``package``.

    ``from a.b import c`` becomes ``from <package>.a.b import c``; ``import a.b`` becomes
    ``import <package>.a.b; from <package> import a`` (it still binds ``a``). Relative imports
    and imports of other packages are left as they are; lines are neither added nor removed.

    Parameters
    ----------
    source : str
        A module's source.
    package : str
        The vendored package (:func:`vendor_name`).
    bundled : tuple of str
        The top-level packages staged under ``package``.

    Returns
    -------
    str
        The rewritten source.

    Raises
    ------
    ValueError
        When an import to rewrite spans several lines (a backslash continuation) or shares its
        line with another statement.
    """
    lines = source.splitlines(keepends=True)
    edits = []  # (line index, start byte, end byte, new text)
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and not node.level:
            if (node.module or "").partition(".")[0] not in bundled:
                continue
            raw = lines[node.lineno - 1].encode("utf-8")
            head = raw[node.col_offset :]
            start = node.col_offset + head.index(node.module.encode())
            edits.append((node.lineno - 1, start, start, f"{package}."))
        elif isinstance(node, ast.Import):
            if not any(a.name.partition(".")[0] in bundled for a in node.names):
                continue
            if node.end_lineno != node.lineno:
                raise ValueError(f"line {node.lineno}: an import over several lines")
            text = _import_text(node, package, bundled)
            edits.append((node.lineno - 1, node.col_offset, node.end_col_offset, text))
    for index, start, end, text in sorted(edits, reverse=True):
        raw = lines[index].encode("utf-8")
        rest = raw[end:].decode("utf-8").strip()
        if text.startswith("import") and rest and not rest.startswith("#"):
            raise ValueError(f"line {index + 1}: an import sharing its line with a statement")
        lines[index] = (raw[:start] + text.encode("utf-8") + raw[end:]).decode("utf-8")
    return "".join(lines)


def entry_script(package: str, shell_module: str, class_name: str) -> str:
    """The top-level script pythonfmu loads (``resources/<package>_fmu.py``).

    Parameters
    ----------
    package : str
        The vendored package (:func:`vendor_name`).
    shell_module : str
        The shell's module in the project (``"fmus.human_fmu"``).
    class_name : str
        The shell class (the model name, ``"Human"``).

    Returns
    -------
    str
        Python source: drops the modules of ``package`` whose file no longer exists, then
        imports the shell class from ``package``.
    """
    return f'''"""pythonfmu's entry point of the {class_name} FMU: the shell class from this FMU's
own copy of robocosim, the package {package} next to this file."""

import ctypes as _ctypes
import os as _os
import sys as _sys

# pythonfmu 0.7 runs this code in this module's namespace at every instantiation, then releases
# the namespace once more than it took it: take the reference it gives back.
_ctypes.pythonapi.Py_IncRef.argtypes = [_ctypes.py_object]
_ctypes.pythonapi.Py_IncRef.restype = None
_ctypes.pythonapi.Py_IncRef(globals())

for _name, _module in list(_sys.modules.items()):
    _file = getattr(_module, "__file__", None)
    if _name.split(".")[0] == "{package}" and _file and not _os.path.exists(_file):
        del _sys.modules[_name]  # from an extraction of this FMU whose folder is gone

from {package}.{shell_module} import {class_name}  # noqa: E402

__all__ = ["{class_name}"]
'''
