"""The output folder of a run: checked first, held by one run at a time, written atomically.

What a reader finds in ``summary.json`` (``"status"``), and what it means:

=================  ===============================================================================
no summary.json    nothing was run into this folder (or it is not a robocosim output folder)
``"running"``      a run is writing into the folder (``pid``, ``host``, ``started``); the other
                   files are not its results. If that process is gone (:func:`read_state` returns
                   ``"killed"``), it died without finishing (``kill -9``, power loss)
``"ok"``           the run completed; every file in ``"files"`` is complete
``"failed"``       the run (or writing its results) failed: ``"error"``; results up to
                   ``"final_time"``
``"interrupted"``  SIGINT or SIGTERM (``"signal"``) stopped the run at ``"final_time"``; results
                   up to that time
=================  ===============================================================================

Every file is first written under a temporary name in the same folder (``.NAME.tmp-PID.EXT``),
flushed to disk and renamed into place (:func:`atomic_path`), ``summary.json`` last, so a file
with its final name is always complete. When a run starts, the previous run's files listed in
its summary and stale temporary files are removed and ``summary.json`` is replaced by the
``"running"`` marker (:func:`mark_running`).

One run per folder: :class:`RunLock` holds ``.robocosim.lock`` with an exclusive ``flock`` and
writes the holder's pid, host and start time into it. The kernel releases a ``flock`` when its
process dies, however it dies, so a lock left behind by a killed run is recognised as stale (no
process holds it) and taken over. ``fcntl.flock`` is used rather than a lock package because the
second run must name the holder, which needs the pid file anyway, and one ``flock`` call is all
the locking there is. ``flock`` works on local file systems; NFS support depends on the mount.

Examples
--------
The states of a folder through one run, in a temporary folder; a second lock on a held folder
is refused, and a run that ends without writing its summary reads as killed:

>>> import os, tempfile
>>> from pathlib import Path
>>> from cosim.results.outdir import (OutputDirError, RunLock, holder, mark_running, prepare,
...                           read_state, write_json)
>>> with tempfile.TemporaryDirectory() as tmp:
...     out = Path(tmp, "run")
...     created = prepare(out)
...     print(created == [out], read_state(out))
...     with RunLock(out):
...         mark_running(out)
...         print(read_state(out), holder(out)["pid"] == os.getpid())
...         try:
...             RunLock(out).acquire()
...         except OutputDirError as e:
...             print("refused:", "is in use by another run" in str(e))
...     print(read_state(out))
...     with RunLock(out):
...         mark_running(out)
...         write_json(out / "summary.json", {"status": "ok", "files": []})
...     print(read_state(out), sorted(os.listdir(out)))
True empty
running True
refused: True
killed
ok ['summary.json']
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import json
import logging
import os
import re
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from cosim.common.processes import pid_alive

log = logging.getLogger("cosim")
LOCK_NAME = ".robocosim.lock"
SUMMARY_NAME = "summary.json"
_TMP = re.compile(r"^\..+\.tmp-(\d+)(\.[^.]*)?$")


class OutputDirError(Exception):
    """The output folder cannot be used (not writable, held by another run, a file name that
    leaves it): exit 2."""


def now_iso() -> str:
    """The current UTC time, ISO 8601 with seconds.

    Returns
    -------
    time : str
        For example ``"2026-01-31T12:00:00+00:00"``.
    """
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def prepare(out: Path) -> list[Path]:
    """Create ``out`` (and missing parents) and check a file can be written into it.

    Returns the folders it created (outermost first). Raises :class:`OutputDirError` naming
    the path when it is a file, on a read-only file system, or otherwise not writable.

    Parameters
    ----------
    out : Path
        The output folder.

    Returns
    -------
    created : list of Path
        The folders that did not exist, outermost first (for :func:`remove_created`).

    Raises
    ------
    OutputDirError
        When ``out`` is a file or no file can be written into it.
    """
    out = Path(out)
    missing = [p for p in [out, *out.parents] if not p.exists()]
    missing.reverse()
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"output folder {out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".robocosim-probe-{os.getpid()}"
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, b"probe\n")
        finally:
            os.close(fd)
            probe.unlink(missing_ok=True)
    except OSError as e:
        what = e.strerror or str(e)
        raise OutputDirError(f"output folder {out}: cannot write there ({what})") from e
    return missing


def remove_created(created: list[Path]) -> None:
    """Remove folders :func:`prepare` created if they are still empty (innermost first).

    Stops at the first folder that cannot be removed (not empty).

    Parameters
    ----------
    created : list of Path
        What :func:`prepare` returned.
    """
    for p in reversed(created):
        try:
            p.rmdir()
        except OSError:
            return


class RunLock:
    """An exclusive lock on an output folder for the life of one run (see the module doc).

    A context manager: ``with RunLock(out): ...`` acquires on entry and releases on exit.
    After acquiring, ``stale`` holds what a dead previous holder wrote (pid, host, started), or
    None.

    Parameters
    ----------
    out : Path
        The output folder (it must exist); the lock file is ``out/.robocosim.lock``.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.path = self.out / LOCK_NAME
        self.fd: int | None = None
        self.stale: dict[str, Any] | None = None  # what a dead holder left, if anything

    def acquire(self) -> RunLock:
        """Take the lock or raise :class:`OutputDirError` naming the process holding it.

        Returns
        -------
        lock : RunLock
            This lock, held; the lock file names this process.

        Raises
        ------
        OutputDirError
            When another run holds the folder (naming its pid, host and start time) or the
            lock file cannot be locked.
        """
        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                os.close(fd)
                if e.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                    raise OutputDirError(f"output folder {self.out}: cannot lock: {e}") from e
                raise OutputDirError(self._busy_message()) from None
            try:  # the file may have been removed by a holder releasing it meanwhile
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            self.fd = fd
            self.stale = _parse(os.pread(fd, 4096, 0))
            if self.stale:
                log.info("output folder %s: taking over the stale lock of %s", self.out, self.stale)
            info = {"pid": os.getpid(), "host": socket.gethostname(), "started": now_iso()}
            os.ftruncate(fd, 0)
            os.pwrite(fd, (json.dumps(info) + "\n").encode(), 0)
            return self
        raise OutputDirError(
            f"output folder {self.out}: cannot lock {self.path} (it keeps changing)"
        )

    def _busy_message(self) -> str:
        h = holder(self.out) or {}
        who = f"pid {h.get('pid', '?')} on host {h.get('host', '?')}"
        pid, here = h.get("pid"), h.get("host") == socket.gethostname()
        if isinstance(pid, int) and here and not pid_alive(pid):  # a forked child holds it
            who += ", which has exited; a process it started still holds the lock"
        since = f", started {h['started']}" if h.get("started") else ""
        return (
            f"output folder {self.out} is in use by another run ({who}{since}; lock file "
            f"{self.path}); wait for it to finish or choose another --out"
        )

    def release(self) -> None:
        """Remove the lock file and give the lock up (nothing when not held)."""
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _parse(raw: bytes) -> dict[str, Any] | None:
    try:
        data = json.loads(raw.decode("utf-8") or "null")
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def holder(out: Path) -> dict[str, Any] | None:
    """The pid/host/start of the live process holding ``out``'s lock, or None if none does.

    Parameters
    ----------
    out : Path
        The output folder.

    Returns
    -------
    holder : dict or None
        ``{"pid", "host", "started"}`` as the holder wrote them (``{}`` when the lock file is
        unreadable); None when no process holds the lock.
    """
    path = Path(out) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return _parse(os.pread(fd, 4096, 0)) or {}
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def temp_name(target: Path) -> Path:
    """The temporary name of ``target`` in its folder: ``.NAME.tmp-PID.EXT``.

    Parameters
    ----------
    target : Path
        The final file name.

    Returns
    -------
    tmp : Path
        The temporary name beside it, with this process's pid.

    Examples
    --------
    >>> temp_name(Path("out/results.csv")).name == f".results.tmp-{os.getpid()}.csv"
    True
    """
    target = Path(target)
    return target.with_name(f".{target.stem}.tmp-{os.getpid()}{target.suffix}")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success flush it and rename it to ``target``.

    On an exception the temporary file is removed and ``target`` is left as it was.

    Parameters
    ----------
    target : Path
        The final file name.

    Yields
    ------
    tmp : Path
        The temporary name (:func:`temp_name`) to write to.
    """
    target = Path(target)
    tmp = temp_name(target)
    try:
        yield tmp
        _fsync(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    with contextlib.suppress(OSError):
        _fsync(target.parent)


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically.

    Parameters
    ----------
    path : Path
        The JSON file.
    data : Any
        Anything ``json.dumps`` takes.
    """
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def inside(out: Path, name: str) -> Path:
    """``out / name``, refusing a name that leaves ``out`` (absolute, ``..``, a symlink out).

    Parameters
    ----------
    out : Path
        The output folder.
    name : str
        A file name relative to it (subfolders allowed).

    Returns
    -------
    path : Path
        ``out / name``.

    Raises
    ------
    OutputDirError
        When the resolved path is not inside ``out``.
    """
    out = Path(out)
    target = out / name
    if Path(name).is_absolute() or not target.resolve().is_relative_to(out.resolve()):
        raise OutputDirError(f"{name!r} is outside the output folder {out}")
    return target


def read_summary(out: Path) -> dict[str, Any] | None:
    """The parsed ``summary.json`` of ``out`` (None when missing or unreadable).

    Parameters
    ----------
    out : Path
        The output folder.

    Returns
    -------
    summary : dict or None
        The summary, None when it is missing, not JSON, or not a JSON object.
    """
    try:
        return _parse((Path(out) / SUMMARY_NAME).read_bytes())
    except OSError:
        return None


def _previous_files(out: Path, summary: dict[str, Any]) -> list[str]:
    names = [f for f in summary.get("files", []) if isinstance(f, str)]
    res = summary.get("results")
    if isinstance(res, str) and not names:
        names = [res, str(Path(res).with_suffix(".npz"))]
    return names


def mark_running(out: Path) -> None:
    """Start a run in ``out`` (whose lock the caller holds): write the ``"running"`` summary,
    then remove the previous run's files and stale temporary files (when the summary cannot be
    written, nothing is removed).

    Temporary files are stale when their pid is this process's or a dead one's.

    Parameters
    ----------
    out : Path
        The output folder.
    """
    out = Path(out)
    old = read_summary(out)
    write_json(  # first: if even this cannot be written, the folder stays as it was
        out / SUMMARY_NAME,
        {
            "status": "running",
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": now_iso(),
        },
    )
    if old is not None:
        for name in _previous_files(out, old):
            with contextlib.suppress(OutputDirError, OSError):
                inside(out, name).unlink(missing_ok=True)
    for p in out.rglob(".*.tmp-*"):
        m = _TMP.match(p.name)
        if (
            m
            and p.is_file()
            and (int(m.group(1)) == os.getpid() or not pid_alive(int(m.group(1))))
        ):
            with contextlib.suppress(OSError):
                p.unlink()


def read_state(out: Path) -> str:
    """What ``out`` holds: "empty", "running", "killed" (marked running, no live holder),
    "ok", "failed", "interrupted", or "unknown" (an unreadable or foreign summary).

    Parameters
    ----------
    out : Path
        The output folder.

    Returns
    -------
    state : str
        One of the states above (the table in the module docstring).
    """
    s = read_summary(out)
    if s is None:
        return "unknown" if (Path(out) / SUMMARY_NAME).exists() else "empty"
    status = s.get("status")
    if status == "running":
        return "running" if holder(out) is not None else "killed"
    return status if status in ("ok", "failed", "interrupted") else "unknown"
