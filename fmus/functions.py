"""Pre-built CasADi functions shipped in an FMU's resources, and loading them fast.

At build time each shell's functions (its module's ``FUNCTIONS``: file key -> builder) are
written to the FMU's ``resources/casadi_functions/`` folder (not ``casadi/``: the resources
folder is on the host's ``sys.path``, where a ``casadi`` folder would pass for the package):

- ``<key>.so`` — the compiled library of :mod:`plant.compiled`, copied from the per-user cache
  (the very file the monolithic reference simulation loads, so both run the same machine code);
  only on Linux with a C compiler at build time; the host needs no compiler;
- ``<key>.casadi`` — the portable ``Function.save`` serialisation, used where the ``.so`` is
  absent or cannot be loaded (other platforms);
- ``manifest.json`` — per key, the function's own name (the symbol inside the ``.so``) and its
  :func:`plant.compiled.function_key`.

Loading either is a few milliseconds, against the tens to hundreds of milliseconds of building
the symbolic model at every instantiation (and the seconds of importing what builds it).
Loaded functions are cached per process by path: CasADi functions are stateless, each instance
evaluates them through its own ``Function.buffer``, so instances stay independent.

Examples
--------
A function written into a resources folder (in a temporary folder, serialised only) and
loaded back; a missing one names the files tried.

>>> import tempfile
>>> x = ca.SX.sym("x")
>>> square = ca.Function("square", [x], [x**2])
>>> with tempfile.TemporaryDirectory() as resources:
...     written = write_function(square, Path(resources) / SUBDIR, compile_c=False)
...     loaded, how = load_function(resources, "square")
...     try:
...         load_function(resources, "cube")
...     except FileNotFoundError as exc:
...         print(exc)
pre-built CasADi function 'cube' not found; tried ['.../casadi_functions/cube.so', '...cube.casadi']
>>> [p.name for p in written], how, float(loaded(3.0))
(['square.casadi'], 'casadi', 9.0)
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from plant import compiled as _compiled

SUBDIR = "casadi_functions"
MANIFEST = "manifest.json"
_CACHE: dict[str, ca.Function] = {}


def write_function(
    fn: ca.Function, folder: Path, key: str | None = None, compile_c: bool = True
) -> list[Path]:
    """Write ``fn`` as ``<key>.casadi`` and, where :mod:`plant.compiled` can compile (or has
    cached) it, ``<key>.so``; record it in ``manifest.json``.

    Parameters
    ----------
    fn : casadi.Function
        The function.
    folder : pathlib.Path
        The ``resources/casadi_functions`` folder (created).
    key : str or None, optional
        File key (default ``None``: the function's name).
    compile_c : bool, optional
        Also ship the compiled library where a compiler is found (default True).

    Returns
    -------
    list of pathlib.Path
        The function files written (``.casadi``, and ``.so`` if compiled; not the manifest).
    """
    key = key or fn.name()
    folder.mkdir(parents=True, exist_ok=True)
    serial = folder / f"{key}.casadi"
    fn.save(str(serial))
    written = [serial]
    suffix = _compiled.library_suffix()
    if compile_c and suffix and _compiled.compiler():
        lib = folder / f"{key}{suffix}"
        shutil.copyfile(_compiled.cached_library(fn), lib)
        written.append(lib)
    manifest_file = folder / MANIFEST
    manifest = json.loads(manifest_file.read_text()) if manifest_file.is_file() else {}
    manifest[key] = {"symbol": fn.name(), "key": _compiled.function_key(fn)}
    manifest_file.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return written


def _symbol(folder: Path, key: str) -> str:
    try:
        return json.loads((folder / MANIFEST).read_text())[key]["symbol"]
    except (OSError, ValueError, KeyError):
        return key


def load_function(
    resources: str | Path | None, key: str, fallback: Callable[[], ca.Function] | None = None
) -> tuple[ca.Function, str]:
    """Load the shipped function ``key`` from ``<resources>/casadi_functions``.

    Tries the compiled ``.so``, then ``.casadi``, then ``fallback()`` (building the symbolic
    model, slow; compiled from the user cache when it is there, never compiled here).

    Parameters
    ----------
    resources : str or pathlib.Path or None
        The FMU's resources folder (``None`` in-process: only ``fallback``).
    key : str
        File key of the function.
    fallback : callable or None, optional
        Builds the function when no file is found (default ``None``).

    Returns
    -------
    function : casadi.Function
        The function (cached per process by path or key).
    how : str
        ``"so"``, ``"casadi"``, ``"cache"`` (the fallback found in the user's compiled
        cache) or ``"built"``.

    Raises
    ------
    FileNotFoundError
        When nothing works; the message names the files tried.
    """
    folder = Path(resources) / SUBDIR if resources else None
    tried = []
    if folder is not None:
        suffix = _compiled.library_suffix()
        if suffix:
            lib = folder / f"{key}{suffix}"
            if lib.is_file():
                return _compiled.load_library(lib, _symbol(folder, key)), "so"
            tried.append(str(lib))
        serial = folder / f"{key}.casadi"
        if serial.is_file():
            path = str(serial.resolve())
            if path not in _CACHE:
                _CACHE[path] = ca.Function.load(path)
            return _CACHE[path], "casadi"
        tried.append(str(serial))
    if fallback is not None:
        name = f"built:{key}"
        if name not in _CACHE:
            fn = fallback()
            _CACHE[name] = _compiled.compiled(fn, build=False)
        fn = _CACHE[name]
        return fn, "cache" if fn.class_name() == "External" else "built"
    raise FileNotFoundError(f"pre-built CasADi function {key!r} not found; tried {tried}")
