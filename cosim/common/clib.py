"""The master's C library (``kernel.c``): compiled on first use, loaded with ctypes.

It holds the stepping kernel (``rk_run``, driven by :mod:`cosim.engine.kernel`), the FMU log
formatter (``rk_logger``, which :class:`cosim.fmi.components.FmuComponent` hands to its FMUs)
and the floating-point environment guard (``rk_fenv_save`` / ``rk_fenv_keep``, used by
:mod:`cosim.engine.execution`). The ctypes mirrors of its structs live here too, because the
library is refused when its own struct sizes (``rk_layout``) differ from theirs.

The library is built once per user and source version in the per-user cache of
:mod:`plant.compiled` (about 0.1 s of gcc -O2); without a C compiler (or with
``ROBOCOSIM_NO_COMPILE=1``) and no cached library, :func:`library` gives ``None`` and the master
runs its Python loop.

Examples
--------
The ctypes mirrors have the sizes of the C structs in ``kernel.c`` (the library reports its
own with ``rk_layout`` and is refused when they differ): an ``rk_op`` is four int32, two
int64, five pointers and one int64; an ``rk_gather`` a pointer, two int32 and a pointer.

>>> import ctypes
>>> from cosim.common.clib import Gather, Op
>>> ptr = ctypes.sizeof(ctypes.c_void_p)
>>> ctypes.sizeof(Op) == 4 * 4 + 2 * 8 + 5 * ptr + 8, ctypes.sizeof(Gather) == 2 * ptr + 2 * 4
(True, True)
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import subprocess
from pathlib import Path
from typing import Any

log = logging.getLogger("cosim")


SOURCE = Path(__file__).with_name("kernel.c")
#: gcc flags of the kernel library (part of its cache key); no FMA contraction, so the time
#: ``start + k*h`` rounds as in Python.
CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared", "-std=c99", "-Wall", "-Wextra")


class Op(ctypes.Structure):
    """One operation of a plan (C ``rk_op``; the operations and conditions: ``kernel.c``).

    Fields: ``op`` (OP_STEP, OP_SET, OP_GET, OP_TABLE, OP_ROW), ``when`` (W_ALWAYS, W_START,
    W_END, W_END_OR_LAST, W_SAMPLE), ``period`` (the instance's decimation), ``type`` (0 Real,
    1 Integer, 2 Boolean), ``n`` (values for SET/GET, bytes for TABLE, runs for ROW), ``first``
    (SET: first gather; ROW: first run), ``component`` and ``fn`` (the FMU's handle and C
    function), ``vr`` (value references), ``dst``, ``table`` (TABLE: row 0) and ``stride``
    (TABLE: bytes per row).
    """

    _fields_ = [
        ("op", ctypes.c_int32),
        ("when", ctypes.c_int32),
        ("period", ctypes.c_int32),
        ("type", ctypes.c_int32),
        ("n", ctypes.c_int64),
        ("first", ctypes.c_int64),
        ("component", ctypes.c_void_p),
        ("fn", ctypes.c_void_p),
        ("vr", ctypes.c_void_p),
        ("dst", ctypes.c_void_p),
        ("table", ctypes.c_void_p),
        ("stride", ctypes.c_int64),
    ]


class Gather(ctypes.Structure):
    """Where one input value of a SET comes from (C ``rk_gather``).

    Fields: ``src`` (the source slot's address), ``type`` (its type code), ``conv`` (0 none,
    1 to Real, 2 to Integer rounding halves away from zero, 3 to Boolean, 6 a Real shifted back
    along its slope, ``cosim.engine.kernel.SHIFTED``) and ``slope`` (the slope's address for 6).
    """

    _fields_ = [("src", ctypes.c_void_p), ("type", ctypes.c_int32), ("conv", ctypes.c_int32),
                ("slope", ctypes.c_void_p)]


class Run(ctypes.Structure):
    """A run of consecutive recorded values copied into the result rows (C ``rk_run_t``).

    Fields: ``dst`` (address of row 0), ``stride`` (bytes per row), ``src`` (the buffer slots'
    address) and ``bytes`` (how many bytes to copy).
    """

    _fields_ = [
        ("dst", ctypes.c_void_p),
        ("stride", ctypes.c_int64),
        ("src", ctypes.c_void_p),
        ("bytes", ctypes.c_int64),
    ]


class PlanStruct(ctypes.Structure):
    """A whole plan (C ``rk_plan``): the operations, gathers and runs, and the time grid.

    Fields: ``ops``/``n_ops``, ``gathers``, ``runs``, ``N`` (macro steps), ``every`` (output
    interval in macro steps), ``exact`` (1 when h divides the span), ``start``, ``stop``, ``h``
    and ``h_last`` [s], ``times`` (the recorder's time array), ``capacity`` (its rows),
    ``progress`` (the cells of a :class:`cosim.engine.progress.Progress`, or NULL), ``sites`` (per
    operation, its site code) and ``check_finite`` (1: a non-finite Real read stops the run).
    """

    _fields_ = [
        ("ops", ctypes.POINTER(Op)),
        ("n_ops", ctypes.c_int64),
        ("gathers", ctypes.POINTER(Gather)),
        ("runs", ctypes.POINTER(Run)),
        ("N", ctypes.c_int64),
        ("every", ctypes.c_int64),
        ("exact", ctypes.c_int64),
        ("start", ctypes.c_double),
        ("stop", ctypes.c_double),
        ("h", ctypes.c_double),
        ("h_last", ctypes.c_double),
        ("times", ctypes.c_void_p),
        ("capacity", ctypes.c_int64),
        ("progress", ctypes.c_void_p),
        ("sites", ctypes.c_void_p),
        ("check_finite", ctypes.c_int64),
    ]


class State(ctypes.Structure):
    """What ``rk_run`` reports (C ``rk_state``): ``row`` (next free result row, in and out),
    and where it stopped: ``k`` (macro step), ``op`` (operation) and ``status`` (FMI status)."""

    _fields_ = [
        ("row", ctypes.c_int64),
        ("k", ctypes.c_int64),
        ("op", ctypes.c_int64),
        ("status", ctypes.c_int64),
    ]


STRUCTS = (Op, Gather, Run, PlanStruct, State)


_LIB: list[Any] = []  # [CDLL or None] once looked up in this process


def library_path() -> Path | None:
    """Where the compiled kernel is (or would be) cached; ``None`` where we do not compile.

    Returns
    -------
    path : Path or None
        ``<cache>/cosim_kernel_<hash><suffix>`` in the per-user cache of
        :mod:`plant.compiled`, the hash covering ``kernel.c`` and :data:`CFLAGS`; None on a
        platform without a shared-library suffix we build for.
    """
    from plant.compiled import cache_dir, library_suffix

    suffix = library_suffix()
    if suffix is None:
        return None
    key = hashlib.sha256(SOURCE.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()[:16]
    return cache_dir() / f"cosim_kernel_{key}{suffix}"


def build(path: Path) -> None:
    """Compile ``kernel.c`` to ``path`` (atomically). RuntimeError without a compiler or when
    it fails (the message has the command and the compiler's output).

    Parameters
    ----------
    path : Path
        The shared library to write (its folder is created).

    Raises
    ------
    RuntimeError
        When there is no C compiler or the compilation fails.
    """
    from plant.compiled import compiler

    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler (gcc or cc) for the stepping kernel")
    path.parent.mkdir(parents=True, exist_ok=True)
    staged = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    cmd = [cc, *CFLAGS, str(SOURCE), "-o", str(staged), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"compiling the stepping kernel failed: {' '.join(cmd)}\n{proc.stderr}")
    os.replace(staged, path)


def library() -> Any | None:
    """The loaded kernel (compiled first if needed and allowed), or ``None`` where it cannot be
    had (see the module docstring). Looked up once per process.

    Returns
    -------
    lib : ctypes.CDLL or None
        The library with ``rk_run``, ``rk_layout`` and ``rk_logger``, its struct layout checked
        against :data:`STRUCTS`; None when it cannot be built or loaded (logged as a warning).
    """
    if _LIB:
        return _LIB[0]
    lib = None
    path = library_path()
    try:
        if path is not None:
            if not path.is_file() and os.environ.get("ROBOCOSIM_NO_COMPILE") != "1":
                build(path)
            if path.is_file():
                lib = ctypes.CDLL(str(path))
                lib.rk_run.restype = ctypes.c_int
                lib.rk_run.argtypes = [
                    ctypes.POINTER(PlanStruct),
                    ctypes.POINTER(State),
                    ctypes.c_int64,
                    ctypes.c_int64,
                    ctypes.c_int64,
                ]
                lib.rk_layout.restype = ctypes.c_int64
                lib.rk_layout.argtypes = [ctypes.c_int]
                for name in ("rk_fenv_save", "rk_fenv_keep"):
                    getattr(lib, name).restype = None
                    getattr(lib, name).argtypes = [ctypes.c_void_p]
                sizes = [ctypes.sizeof(s) for s in STRUCTS]
                if [lib.rk_layout(i) for i in range(len(STRUCTS))] != sizes:
                    raise RuntimeError(f"{path}: struct layout differs from cosim/common/clib.py")
    except (OSError, RuntimeError) as e:
        log.warning("stepping kernel unavailable, the Python loop runs: %s", e)
        lib = None
    _LIB.append(lib)
    return lib


class LogEnv(ctypes.Structure):
    """The logger environment the C logger receives: ``sink`` (the Python callback's address)
    and ``env`` (passed on to it)."""

    _fields_ = [("sink", ctypes.c_void_p), ("env", ctypes.c_void_p)]


def formatting_logger(sink: Any) -> tuple[Any, Any] | None:
    """``(logger, environment)`` for ``fmi2CallbackFunctions``: the kernel library's C logger,
    which formats an FMU's printf-style message and passes it to ``sink`` (a ctypes
    ``fmi2CallbackLoggerTYPE`` callback, kept alive by the caller) already formatted; ``None``
    without the library (then the sink gets the format string itself).

    Parameters
    ----------
    sink : ctypes callback
        An ``fmi2CallbackLoggerTYPE`` callback; the caller keeps it (and the returned
        environment) alive while the FMU may log.

    Returns
    -------
    logger_env : tuple or None
        ``(address of rk_logger, LogEnv)``, or None without the library.
    """
    lib = library()
    if lib is None:
        return None
    env = LogEnv(ctypes.cast(sink, ctypes.c_void_p).value, None)
    return ctypes.cast(lib.rk_logger, ctypes.c_void_p).value, env
