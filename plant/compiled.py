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
    """``".so"`` where we compile (Linux on x86-64 or aarch64), else ``None``."""
    if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64", "aarch64"):
        return ".so"
    return None


def compiler() -> str | None:
    """Path of the C compiler used (``$CC``, ``gcc`` or ``cc``), or ``None``."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and (path := shutil.which(name)):
            return path
    return None


def cache_dir() -> Path:
    """The per-user folder of compiled libraries (see the module docstring)."""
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
    """Hash of the function's serialisation, the CasADi version and :data:`CFLAGS` (16 hex)."""
    h = hashlib.sha256()
    h.update(f"casadi {ca.__version__} {' '.join(CFLAGS)}\n".encode())
    h.update(fn.serialize().encode())
    return h.hexdigest()[:16]


def library_path(fn: ca.Function) -> Path | None:
    """Where the compiled library of ``fn`` is (or would be) cached; ``None`` off Linux."""
    suffix = library_suffix()
    if suffix is None:
        return None
    return cache_dir() / f"{fn.name()}_{function_key(fn)}{suffix}"


def compile_library(fn: ca.Function, path: Path) -> Path:
    """Generate C for ``fn`` and compile it to ``path`` (written atomically).

    Raises RuntimeError naming the function, the command and the compiler's message when there
    is no compiler or it fails.
    """
    compile_many([(fn, path)])
    return path


def compile_many(jobs: list[tuple[ca.Function, Path]], workers: int | None = None) -> None:
    """Compile several functions: C generated one after the other, then up to ``workers``
    (default: the CPU count) compilers run at once. Each library is written atomically
    (concurrent builders of the same key do not collide). RuntimeError as
    :func:`compile_library`."""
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
    """``casadi.external(name, path)``, once per process and path."""
    key = str(Path(path).resolve())
    fn = _LOADED.get(key)
    if fn is None:
        fn = _LOADED[key] = ca.external(name, key)
    return fn


def _can_compile() -> bool:
    return os.environ.get("ROBOCOSIM_NO_COMPILE") != "1" and compiler() is not None


def compiled(fn: ca.Function, build: bool = True) -> ca.Function:
    """The compiled version of ``fn`` (from the cache, compiling it first if needed and
    ``build``), or ``fn`` itself where nothing can be compiled (no compiler, not Linux, or
    ``ROBOCOSIM_NO_COMPILE=1``).

    The result has the same name, inputs and outputs; evaluate it through
    :class:`BufferedCall` for speed.
    """
    return compiled_all([fn], build)[0]


def compiled_all(fns: list[ca.Function], build: bool = True) -> list[ca.Function]:
    """:func:`compiled` for several functions, the missing ones compiled in parallel."""
    paths = [library_path(fn) for fn in fns]
    missing = [(fn, p) for fn, p in zip(fns, paths, strict=True) if p and not p.is_file()]
    if missing and build and _can_compile():
        compile_many(missing)
    return [
        load_library(p, fn.name()) if p is not None and p.is_file() else fn
        for fn, p in zip(fns, paths, strict=True)
    ]


def cached_library(fn: ca.Function) -> Path:
    """Path of the compiled library of ``fn`` in the cache, compiling it if needed (for the FMU
    build, which ships it). Raises RuntimeError off Linux or without a compiler."""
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
