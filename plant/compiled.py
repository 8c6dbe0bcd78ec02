"""Compiled CasADi functions: C code generation + gcc + ``casadi.external``, cached per user.

One mechanism serves everything that evaluates a model function numerically: the step-wise
components (so the monolithic reference runs compiled code), the Python FMU shells (which load
the very same library shipped in the FMU's resources, so a host needs no compiler) and the FMU
build (which copies the library from this cache).

- :func:`compiled` returns a compiled version of a ``casadi.Function`` (same inputs, outputs and
  name), or the function itself when no C compiler is available or compiling is disabled.
- Libraries live in a per-user cache folder, ``$ROBOCOSIM_CACHE`` or
  ``$XDG_CACHE_HOME/robocosim/casadi`` (default ``~/.cache/robocosim/casadi``), named
  ``<function name>_<key>.so`` where ``key`` hashes ``Function.serialize()``, the CasADi version
  and the compiler flags: a changed equation gets a new library, never a stale one.
- ``ROBOCOSIM_NO_COMPILE=1`` disables compiling (cached libraries are still used).

The C code is compiled with ``-O2 -ffp-contract=off``: no FMA contraction, so the library rounds
like CasADi's own virtual machine operation by operation (measured: bit-identical results for
the plant and trajectory steps). Compiling is a one-off per function and user (the 6-joint plant
step with 4 RK4 substeps: ~20 s with gcc -O2 on 2 cores; most functions: a few seconds).
Loading a cached library takes about a millisecond; calls through ``Function.buffer`` cost a few
microseconds against hundreds for the interpreted function.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

#: gcc flags of every library (part of the cache key).
CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
#: Loaded libraries by path (a library is dlopen'ed once per process; functions are stateless).
_LOADED: dict[str, ca.Function] = {}


def library_suffix() -> str | None:
    """``".so"`` where we compile (Linux on x86-64 or aarch64), else ``None``.

    Returns
    -------
    str or None
        The file suffix of the compiled libraries, or None on a platform without them.
    """
    if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64", "aarch64"):
        return ".so"
    return None


def compiler() -> str | None:
    """Path of the C compiler used (``$CC``, ``gcc`` or ``cc``), or ``None``.

    Returns
    -------
    str or None
        The first of ``$CC``, ``gcc``, ``cc`` found on ``PATH``, or None when there is none.
    """
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and (path := shutil.which(name)):
            return path
    return None


def cache_dir() -> Path:
    """The per-user folder of compiled libraries (see the module docstring).

    Returns
    -------
    pathlib.Path
        ``$ROBOCOSIM_CACHE``, else ``$XDG_CACHE_HOME/robocosim/casadi``, else
        ``~/.cache/robocosim/casadi`` (a per-user folder in the temporary directory when there is
        no home directory). It need not exist yet.
    """
    env = os.environ.get("ROBOCOSIM_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    if not base:
        try:
            base = Path.home() / ".cache"
        except RuntimeError:  # no home directory: a per-user folder in the temporary directory
            base = Path(tempfile.gettempdir()) / f"robocosim-{os.getuid()}"
    return Path(base) / "robocosim" / "casadi"


def function_key(fn: ca.Function) -> str:
    """Hash of the function's serialisation, the CasADi version and :data:`CFLAGS` (16 hex).

    Parameters
    ----------
    fn : casadi.Function
        The function to key.

    Returns
    -------
    str
        The first 16 hex digits of a SHA-256: a changed expression, CasADi version or flag gives
        another key.
    """
    h = hashlib.sha256()
    h.update(f"casadi {ca.__version__} {' '.join(CFLAGS)}\n".encode())
    h.update(fn.serialize().encode())
    return h.hexdigest()[:16]


def library_path(fn: ca.Function) -> Path | None:
    """Where the compiled library of ``fn`` is (or would be) cached; ``None`` off Linux.

    Parameters
    ----------
    fn : casadi.Function
        The function.

    Returns
    -------
    pathlib.Path or None
        ``<cache_dir>/<name>_<key>.so``, or None where :func:`library_suffix` is None.
    """
    suffix = library_suffix()
    if suffix is None:
        return None
    return cache_dir() / f"{fn.name()}_{function_key(fn)}{suffix}"


def compile_library(fn: ca.Function, path: Path) -> Path:
    """Generate C for ``fn`` and compile it to ``path`` (written atomically).

    Parameters
    ----------
    fn : casadi.Function
        The function to compile.
    path : pathlib.Path
        The shared library to write (its folder is created).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    RuntimeError
        When there is no compiler or it fails (the message names the function, the command and
        the compiler's output).
    """
    compile_many([(fn, path)])
    return path


def compile_many(jobs: list[tuple[ca.Function, Path]], workers: int | None = None) -> None:
    """Compile several functions: C generated one after the other, then compilers run at once.

    Each library is written atomically (concurrent builders of the same key do not collide).

    Parameters
    ----------
    jobs : list of (casadi.Function, pathlib.Path)
        Each function and the shared library to write for it.
    workers : int or None, optional
        How many compilers run at once; None (default) is the CPU count.

    Raises
    ------
    RuntimeError
        As :func:`compile_library`: no compiler, or a compiler that fails.
    """
    cc = compiler()
    if cc is None and jobs:
        names = ", ".join(repr(fn.name()) for fn, _ in jobs)
        raise RuntimeError(f"no C compiler (gcc or cc) to compile CasADi functions {names}")
    workers = workers or os.cpu_count() or 1
    pending = []
    with tempfile.TemporaryDirectory(prefix="rcs_cg_") as tmp:
        for i, (fn, path) in enumerate(jobs):
            folder = Path(tmp) / str(i)
            folder.mkdir()
            c_name = f"{fn.name()}.c"
            gen = ca.CodeGenerator(c_name, {"with_header": False})
            gen.add(fn)
            gen.generate(str(folder) + os.sep)
            cmd = [cc, *CFLAGS, str(folder / c_name), "-o", str(folder / path.name)]
            pending.append((fn, Path(path), cmd))
        running: list = []
        for k, (fn, path, cmd) in enumerate(pending):
            running.append((fn, path, cmd, subprocess.Popen(cmd, stderr=subprocess.PIPE)))
            if len(running) >= workers or k == len(pending) - 1:
                for fn_, path_, cmd_, proc in running:
                    _, err = proc.communicate()
                    if proc.returncode != 0:
                        raise RuntimeError(
                            f"compiling CasADi function {fn_.name()!r} failed: {' '.join(cmd_)}\n"
                            + err.decode(errors="replace")
                        )
                    path_.parent.mkdir(parents=True, exist_ok=True)
                    staged = path_.with_name(f".{path_.name}.{os.getpid()}.tmp")
                    shutil.copyfile(cmd_[-1], staged)
                    os.replace(staged, path_)
                running = []


def load_library(path: str | Path, name: str) -> ca.Function:
    """``casadi.external(name, path)``, once per process and path.

    Parameters
    ----------
    path : str or pathlib.Path
        A shared library written by :func:`compile_library`.
    name : str
        The name of the function in it (the ``casadi.Function`` name).

    Returns
    -------
    casadi.Function
        The loaded function (the same object on later calls with the same path).
    """
    key = str(Path(path).resolve())
    fn = _LOADED.get(key)
    if fn is None:
        fn = _LOADED[key] = ca.external(name, key)
    return fn


def _can_compile() -> bool:
    return os.environ.get("ROBOCOSIM_NO_COMPILE") != "1" and compiler() is not None


def compiled(fn: ca.Function, build: bool = True) -> ca.Function:
    """The compiled version of ``fn``, or ``fn`` itself where nothing can be compiled.

    The library comes from the cache, compiled first if it is missing and ``build`` is true;
    nothing can be compiled without a compiler, off Linux, or with ``ROBOCOSIM_NO_COMPILE=1``.
    The result has the same name, inputs and outputs; evaluate it through
    :class:`BufferedCall` for speed.

    Parameters
    ----------
    fn : casadi.Function
        The function.
    build : bool, optional
        Compile a missing library (default); False uses only the cache.

    Returns
    -------
    casadi.Function
        The compiled function, or ``fn``.
    """
    return compiled_all([fn], build)[0]


def compiled_all(fns: list[ca.Function], build: bool = True) -> list[ca.Function]:
    """:func:`compiled` for several functions, the missing ones compiled in parallel.

    Parameters
    ----------
    fns : list of casadi.Function
        The functions.
    build : bool, optional
        Compile missing libraries (default); False uses only the cache.

    Returns
    -------
    list of casadi.Function
        For each of ``fns``, its compiled version or the function itself.
    """
    paths = [library_path(fn) for fn in fns]
    missing = [(fn, p) for fn, p in zip(fns, paths, strict=True) if p and not p.is_file()]
    if missing and build and _can_compile():
        compile_many(missing)
    return [
        load_library(p, fn.name()) if p is not None and p.is_file() else fn
        for fn, p in zip(fns, paths, strict=True)
    ]


def cached_library(fn: ca.Function) -> Path:
    """Path of the compiled library of ``fn`` in the cache, compiling it if needed.

    For the FMU build, which ships the library.

    Parameters
    ----------
    fn : casadi.Function
        The function.

    Returns
    -------
    pathlib.Path
        The library in :func:`cache_dir`.

    Raises
    ------
    RuntimeError
        Off Linux, or when the library is missing and cannot be compiled.
    """
    path = library_path(fn)
    if path is None:
        raise RuntimeError(f"no compiled libraries on {sys.platform}/{platform.machine()}")
    if not path.is_file():
        compile_library(fn, path)
    return path


class BufferedCall:
    """Evaluate a CasADi function on preallocated numpy buffers (``Function.buffer``).

    Fill ``args[i]`` in place, call, read ``res[i]`` (float64 arrays of the nonzero counts,
    reused between calls). ``args`` are consecutive views of one array ``args_flat`` and ``res``
    of ``res_flat`` (so consecutive arguments fill in one copy). About 0.3 µs of overhead per
    call. The buffer, its trigger and the arrays live as long as this object (a trigger
    outliving its arrays would crash).

    Parameters
    ----------
    fn : casadi.Function
        The function to evaluate (compiled or not); dense inputs and outputs are filled in
        column-major order.

    Examples
    --------
    >>> import casadi as ca
    >>> from plant.compiled import BufferedCall
    >>> x = ca.SX.sym("x", 2)
    >>> call = BufferedCall(ca.Function("f", [x], [ca.sumsqr(x), 2 * x]))
    >>> call.args[0][:] = [3.0, 4.0]
    >>> call()
    >>> float(call.res[0][0]), call.res[1].tolist()
    (25.0, [6.0, 8.0])
    """

    def __init__(self, fn: ca.Function) -> None:
        import numpy as np

        def views(sizes: list[int]) -> tuple[np.ndarray, list[np.ndarray]]:
            flat = np.zeros(sum(sizes))
            offsets = np.cumsum([0, *sizes])
            return flat, [flat[a:b] for a, b in zip(offsets[:-1], offsets[1:], strict=True)]

        self.fn = fn
        self._buf, self._eval = fn.buffer()
        self.args_flat, self.args = views([fn.nnz_in(i) for i in range(fn.n_in())])
        self.res_flat, self.res = views([fn.nnz_out(i) for i in range(fn.n_out())])
        for i, a in enumerate(self.args):
            self._buf.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buf.set_res(i, memoryview(r))

    def __call__(self) -> None:
        self._eval()
