"""What a Python FMU leaves in the host's interpreter, and how the shells tidy it up.

A pythonfmu FMU runs in an interpreter that outlives its instances, shared with every other
Python FMU of the process. Two things follow:

- **Module caches hold CasADi objects.** ``functools.cache`` builders in :mod:`plant` and
  :mod:`controllers` and the loaded-function caches of :mod:`fmus.functions` and
  :mod:`plant.compiled` keep CasADi Functions alive for the life of the interpreter. In a host
  that is not Python, pythonfmu finalises the interpreter from a library destructor at process
  exit, after CasADi's own C++ library has been torn down; a CasADi Function released then
  calls into freed code (SIGSEGV in ``Py_FinalizeEx`` → ``lru_cache_dealloc`` →
  ``casadi::SXFunction::~SXFunction``). :func:`release_casadi` empties those caches; the shells
  call it from ``fmi2Terminate`` once no other instance of a robocosim Python FMU is live, after
  dropping their own model objects (a shell is in a reference cycle with its registered
  getters, so it is otherwise freed only by the collector, too late). Building a function
  again after that costs milliseconds (loading the shipped library) to a second (building it).
- **Imported modules point at the FMU's resources folder.** Each FMU imports its bundled code
  under a package of its own (:mod:`fmus.vendor`), so no other FMU and no installed robocosim
  shares it. But a host such as ``fmpy.simulate_fmu`` extracts an FMU to a temporary folder and
  deletes it afterwards; the same FMU simulated again in that process would find its modules
  already imported, with their data files (the robot catalog) and not-yet-imported submodules
  in a folder that is gone. :func:`forget_stale_modules` (and the FMU's entry script, before
  it imports anything) drops project modules whose file no longer exists, so that the next
  import takes them from the resources of the FMU being instantiated (first on ``sys.path``:
  pythonfmu inserts it at every instantiation).

Importing this module (every shell does) checks that the host's Python has the third-party
modules of the FMU's ``resources/requirements.txt``; without them the import fails with a
message naming them, which pythonfmu reports as ``fmi2Fatal`` from ``fmi2Instantiate``.

Examples
--------
A project module whose file is gone (its FMU's folder was deleted) is forgotten, so the next
import finds the current one:

>>> import sys, types
>>> gone = types.ModuleType("plant._deleted_example")
>>> gone.__file__ = "/nonexistent/plant/_deleted_example.py"
>>> sys.modules["plant._deleted_example"] = gone
>>> forget_stale_modules(), "plant._deleted_example" in sys.modules
(['plant._deleted_example'], False)
"""

from __future__ import annotations

import gc
import importlib.util
import os
import sys
import weakref
from typing import Any

#: The project packages an FMU bundles (and whose modules this module manages).
PROJECT_PACKAGES = ("plant", "controllers", "fmus")
#: The package they are staged under in a Python FMU (``"robocosim_human_<hash>."``, see
#: :mod:`fmus.vendor`); ``""`` where robocosim is imported as itself.
VENDOR_PREFIX = __name__[: -len("fmus.lifetime")]

_LIVE: weakref.WeakSet = weakref.WeakSet()

#: Third-party modules every shell needs in the host's Python (resources/requirements.txt).
REQUIRED_MODULES = ("numpy", "casadi", "tomli_w")


def _missing_modules() -> list[str]:
    """Required modules the host's Python cannot import (a namespace folder of that name on
    ``sys.path`` does not count)."""
    missing = []
    for name in REQUIRED_MODULES:
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
        if spec is None or spec.origin is None:
            missing.append(name)
    return missing


if _missing_modules():  # fails the import of the FMU's class: fmi2Instantiate logs fmi2Fatal
    raise ImportError(
        f"robocosim Python FMU: the host's Python {sys.version.split()[0]} "
        f"({sys.executable or 'embedded'}) cannot import {', '.join(_missing_modules())}; "
        "install the packages of the FMU's resources/requirements.txt into it"
    )


def _project_modules() -> list[tuple[str, Any]]:
    return [
        (name, module)
        for name, module in list(sys.modules.items())
        if module is not None
        and name.startswith(VENDOR_PREFIX)
        and name[len(VENDOR_PREFIX) :].split(".")[0] in PROJECT_PACKAGES
    ]


def forget_stale_modules() -> list[str]:
    """Remove from ``sys.modules`` every project module whose source file no longer exists
    (its FMU's extracted folder was deleted).

    Returns
    -------
    list of str
        The names of the modules removed.
    """
    stale = []
    for name, module in _project_modules():
        path = getattr(module, "__file__", None)
        if path and not os.path.exists(path):
            stale.append(name)
    for name in stale:
        del sys.modules[name]
    return stale


def _holds_casadi(value: Any) -> bool:
    kind = type(value)
    return kind.__module__.startswith("casadi") or kind.__name__ == "BufferedCall"


def release_casadi() -> int:
    """Empty every module-level cache of the project that may hold CasADi objects
    (``functools.cache`` functions and private dicts of CasADi values), then collect garbage.

    Returns
    -------
    int
        The number of caches emptied.
    """
    emptied = 0
    for _, module in _project_modules():
        for attr, value in list(vars(module).items()):
            if hasattr(value, "cache_clear") and hasattr(value, "cache_info"):
                if value.cache_info().currsize:
                    value.cache_clear()
                    emptied += 1
            elif (
                attr.startswith("_")
                and isinstance(value, dict)
                and any(_holds_casadi(v) for v in value.values())
            ):
                value.clear()
                emptied += 1
    gc.collect()
    return emptied


def register(instance: Any) -> None:
    """Count ``instance`` as a live FMU instance of this process (held weakly).

    Parameters
    ----------
    instance : object
        The shell instance (:class:`fmus.shell.Shell` registers itself at construction).
    """
    _LIVE.add(instance)


def retire(instance: Any) -> bool:
    """``instance`` has terminated: collect garbage (instances freed without terminating are
    in cycles), and if no live instance is left, release the CasADi caches.

    Parameters
    ----------
    instance : object
        The instance that terminated.

    Returns
    -------
    bool
        Whether the caches were released (:func:`release_casadi`).
    """
    _LIVE.discard(instance)
    gc.collect()
    if len(_LIVE):
        return False
    release_casadi()
    return True
