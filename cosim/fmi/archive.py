"""Reading zip archives (FMUs, SSPs) that may be hostile: limits checked before extracting.

Every member of an archive is checked against its central-directory header before anything is
written, and the whole archive is refused if one member fails:

- a name that is absolute (``/x``, ``\\x``, ``C:x``) or has a ``..`` component (it would be
  written outside the extraction folder);
- an uncompressed size above ``max_member`` bytes;
- a compression ratio (uncompressed / compressed size) above ``max_ratio``, for members larger
  than ``ratio_floor`` bytes (small files of zeros compress well and are harmless);
- a total uncompressed size of all members above ``max_total`` bytes.

While extracting, the bytes actually written are counted too, so a header that understates a
member's size cannot get past the limits.

Defaults (:data:`DEFAULT_LIMITS`): 512 MiB per member, 2 GiB in total, ratio 200 above 1 MiB.
Extraction folders (:func:`temp_folder`) are named after the process and removed at exit; the
folders of processes that were killed (``kill -9``) are removed by the next run on the host.

The limits are set per process by environment variables holding a byte count with an optional
``K``/``M``/``G`` suffix (powers of 1024) or, for the ratio, a number:
``ROBOCOSIM_ZIP_MAX_MEMBER``, ``ROBOCOSIM_ZIP_MAX_TOTAL``, ``ROBOCOSIM_ZIP_MAX_RATIO``.

Examples
--------
Tiny archives built in a temporary folder: 2 MiB of zeros deflate about 1000-fold, which the
default ratio limit refuses; a ``..`` member is refused before anything is written; an FMU's
FMI version is read before any parser sees the rest.

>>> import tempfile, zipfile
>>> from pathlib import Path
>>> from cosim.fmi.archive import ArchiveError, Limits, MiB, extract, fmu_problem, problems
>>> with tempfile.TemporaryDirectory() as tmp:
...     bomb = Path(tmp, "bomb.zip")
...     with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
...         z.writestr("zeros.bin", bytes(2 * MiB))
...     print(problems(bomb))
...     print(problems(bomb, Limits(max_ratio=5000.0)))
...     escape = Path(tmp, "escape.zip")
...     with zipfile.ZipFile(escape, "w") as z:
...         z.writestr("../outside.txt", "x")
...     try:
...         extract(escape, Path(tmp, "out"))
...     except ArchiveError as e:
...         print(e, "| extracted:", Path(tmp, "out").exists())
...     fmu1 = Path(tmp, "Model.fmu")
...     with zipfile.ZipFile(fmu1, "w") as z:
...         z.writestr("modelDescription.xml", '<fmiModelDescription fmiVersion="1.0"/>')
...     print(fmu_problem(fmu1))
["member 'zeros.bin' expands ...-fold (2 MiB from ... bytes); at most 200-fold (...)"]
[]
escape.zip: refused: member '../outside.txt' has a '..' component; members must stay inside
the archive | extracted: False
Model.fmu: FMI 1.0 is not supported; robocosim runs FMI 2.0 and 3.0 co-simulation FMUs
"""

from __future__ import annotations

import atexit
import os
import re
import shutil
import socket
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from cosim.common.processes import pid_alive

MiB = 1024**2
ENV = {
    "max_member": "ROBOCOSIM_ZIP_MAX_MEMBER",
    "max_total": "ROBOCOSIM_ZIP_MAX_TOTAL",
    "max_ratio": "ROBOCOSIM_ZIP_MAX_RATIO",
}
_SIZE = re.compile(r"^\s*(\d+)\s*([KMG]?)(?:i?B)?\s*$", re.IGNORECASE)
_CHUNK = 1 << 20


class ArchiveError(Exception):
    """An archive is unreadable or breaks a limit; the message names the file and members."""


@dataclass(frozen=True)
class Limits:
    """Limits on one archive (bytes, and a dimensionless ratio).

    Parameters
    ----------
    max_member : int, default 512 MiB
        Largest uncompressed size of one member [bytes].
    max_total : int, default 2 GiB
        Largest uncompressed size of all members together [bytes].
    max_ratio : float, default 200
        Largest compression ratio (uncompressed / compressed size) of a member [-].
    ratio_floor : int, default 1 MiB
        Members up to this uncompressed size [bytes] are exempt from ``max_ratio``.
    """

    max_member: int = 512 * MiB
    max_total: int = 2048 * MiB
    max_ratio: float = 200.0
    ratio_floor: int = 1 * MiB


DEFAULT_LIMITS = Limits()


def _parse_size(name: str, text: str) -> int:
    m = _SIZE.match(text)
    if not m:
        raise ArchiveError(f"{name} = {text!r}: expected a byte count such as 1000, 64M or 2G")
    return int(m.group(1)) * 1024 ** " KMG".index((m.group(2) or " ").upper())


def limits_from_env(env: dict[str, str] | None = None) -> Limits:
    """The limits with any ``ROBOCOSIM_ZIP_*`` environment variable applied.

    Parameters
    ----------
    env : dict of str to str, optional
        The environment to read; None (default) reads ``os.environ``. Unset or blank
        variables keep the default.

    Returns
    -------
    limits : Limits
        :data:`DEFAULT_LIMITS` with the variables given applied.

    Raises
    ------
    ArchiveError
        When a size is not a byte count (``1000``, ``64M``, ``2G``) or the ratio is not a
        number >= 1; the message names the variable.

    Examples
    --------
    >>> lim = limits_from_env({"ROBOCOSIM_ZIP_MAX_MEMBER": "64M", "ROBOCOSIM_ZIP_MAX_RATIO": "50"})
    >>> lim.max_member == 64 * 1024**2, lim.max_ratio, lim.max_total == DEFAULT_LIMITS.max_total
    (True, 50.0, True)
    """
    env = os.environ if env is None else env
    kw: dict[str, float | int] = {}
    for field, var in ENV.items():
        text = env.get(var)
        if text is None or not text.strip():
            continue
        if field == "max_ratio":
            try:
                ratio = float(text)
            except ValueError:
                ratio = float("nan")
            if not ratio >= 1:
                raise ArchiveError(f"{var} = {text!r}: expected a number >= 1")
            kw[field] = ratio
        else:
            kw[field] = _parse_size(var, text)
    return Limits(**kw)


def _bad_name(name: str) -> str | None:
    posix = name.replace("\\", "/")
    if posix.startswith("/") or re.match(r"^[A-Za-z]:", posix):
        return "an absolute path"
    if ".." in PurePosixPath(posix).parts:
        return "a '..' component"
    return None


def _size(n: float) -> str:
    for unit, f in (("GiB", 1024**3), ("MiB", MiB), ("KiB", 1024)):
        if n >= f:
            return f"{n / f:.4g} {unit}"
    return f"{n:.0f} bytes"


def problems(path: str | Path, limits: Limits | None = None) -> list[str]:
    """Every reason to refuse the archive ``path`` (empty when it is safe to extract).

    Raises :class:`ArchiveError` when the file is not a readable zip archive.

    Parameters
    ----------
    path : str or Path
        The archive.
    limits : Limits, optional
        The limits; None (default) takes :func:`limits_from_env`.

    Returns
    -------
    reasons : list of str
        One message per member (and for the total) that breaks a limit, naming the member,
        its size and the limit with its environment variable.

    Raises
    ------
    ArchiveError
        When the file cannot be read as a zip archive.
    """
    path = Path(path)
    lim = limits or limits_from_env()
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (OSError, zipfile.BadZipFile) as e:
        raise ArchiveError(f"{path.name}: not a readable zip archive: {e}") from e
    found: list[str] = []
    total = 0
    for info in infos:
        name = info.filename
        if (why := _bad_name(name)) is not None:
            found.append(f"member '{name}' has {why}; members must stay inside the archive")
        size = info.file_size
        total += size
        if size > lim.max_member:
            found.append(
                f"member '{name}' is {_size(size)} uncompressed; at most "
                f"{_size(lim.max_member)} per member ({ENV['max_member']})"
            )
        elif size > lim.ratio_floor and size > lim.max_ratio * max(info.compress_size, 1):
            ratio = size / max(info.compress_size, 1)
            found.append(
                f"member '{name}' expands {ratio:.0f}-fold ({_size(size)} from "
                f"{info.compress_size} bytes); at most {lim.max_ratio:g}-fold ({ENV['max_ratio']})"
            )
    if total > lim.max_total:
        found.append(
            f"the members are {_size(total)} uncompressed in total; at most "
            f"{_size(lim.max_total)} ({ENV['max_total']})"
        )
    return found


def check(path: str | Path, limits: Limits | None = None) -> None:
    """Raise :class:`ArchiveError` naming the archive and every member that breaks a limit.

    Parameters
    ----------
    path : str or Path
        The archive.
    limits : Limits, optional
        The limits; None (default) takes :func:`limits_from_env`.

    Raises
    ------
    ArchiveError
        When the file is not a readable zip archive or :func:`problems` finds any reason;
        the message is ``"<file>: refused: "`` and every reason.
    """
    found = problems(path, limits)
    if found:
        raise ArchiveError(f"{Path(path).name}: refused: " + "; ".join(found))


def extract(path: str | Path, target: str | Path, limits: Limits | None = None) -> Path:
    """Check ``path`` (see :func:`check`), then extract it into ``target``; returns ``target``.

    Nothing is written when the check fails. A member whose data exceed its declared size or
    the limits while being written stops the extraction (:class:`ArchiveError`) and the partly
    extracted ``target`` is removed.

    File modes stored in the archive are kept (always readable and writable by the owner).

    Parameters
    ----------
    path : str or Path
        The archive.
    target : str or Path
        The folder to extract into (created if missing).
    limits : Limits, optional
        The limits; None (default) takes :func:`limits_from_env`.

    Returns
    -------
    target : Path
        The folder extracted into.

    Raises
    ------
    ArchiveError
        When the check fails, a member's data exceed its header or the limits, or the
        archive cannot be read while extracting.
    """
    path, target = Path(path), Path(target)
    lim = limits or limits_from_env()
    check(path, lim)
    target.mkdir(parents=True, exist_ok=True)
    root = target.resolve()
    total = 0
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                dest = (root / info.filename.replace("\\", "/")).resolve()
                if not dest.is_relative_to(root):
                    raise ArchiveError(f"{path.name}: member '{info.filename}' leaves the folder")
                if info.is_dir():
                    dest.mkdir(parents=True, exist_ok=True)
                    continue
                dest.parent.mkdir(parents=True, exist_ok=True)
                written = 0
                budget = min(info.file_size, lim.max_member)
                with z.open(info) as src, open(dest, "wb") as out:
                    while chunk := src.read(_CHUNK):
                        written += len(chunk)
                        total += len(chunk)
                        if written > budget or total > lim.max_total:
                            raise ArchiveError(
                                f"{path.name}: member '{info.filename}' holds more data than "
                                f"its header declares or the limits allow ({written} bytes)"
                            )
                        out.write(chunk)
                mode = (info.external_attr >> 16) & 0o777
                if mode:
                    os.chmod(dest, mode | 0o600)
    except (ArchiveError, OSError, zipfile.BadZipFile, EOFError) as e:
        shutil.rmtree(target, ignore_errors=True)
        if isinstance(e, ArchiveError):
            raise
        raise ArchiveError(f"{path.name}: cannot extract: {e}") from e
    return target


def read_member(path: str | Path, name: str, limits: Limits | None = None) -> bytes | None:
    """The bytes of member ``name`` of a checked archive, or None when it has no such member.

    Parameters
    ----------
    path : str or Path
        The archive.
    name : str
        The member's name inside the archive (``"modelDescription.xml"``).
    limits : Limits, optional
        The limits the archive is checked against; None (default) takes
        :func:`limits_from_env`.

    Returns
    -------
    data : bytes or None
        The member's uncompressed bytes, None when the archive has no member ``name``.

    Raises
    ------
    ArchiveError
        When the archive is unreadable or breaks a limit.
    """
    check(path, limits)
    with zipfile.ZipFile(path) as z:
        try:
            return z.read(name)
        except KeyError:
            return None


def fmu_problem(path: str | Path) -> str | None:
    """Why the file at ``path`` cannot be used as an FMU, checked before any XML parser or
    fmpy reads it: the archive limits, a missing modelDescription.xml, an FMI version other
    than 2.0 and 3.0. None when it can be read.

    Parameters
    ----------
    path : str or Path
        The FMU file.

    Returns
    -------
    reason : str or None
        The message naming the file, or None when the FMU can be read.
    """
    import xml.etree.ElementTree as ET

    path = Path(path)
    try:
        xml = read_member(path, "modelDescription.xml")
    except ArchiveError as e:
        return str(e)
    if xml is None:
        return f"{path.name} has no modelDescription.xml; expected an FMU (a zip archive)"
    try:
        version = ET.fromstring(xml).get("fmiVersion")
    except ET.ParseError as e:
        return f"{path.name}: modelDescription.xml is not valid XML: {e}"
    if version not in ("2.0", "3.0"):
        return (
            f"{path.name}: FMI {version} is not supported; robocosim runs FMI 2.0 and 3.0 "
            "co-simulation FMUs"
        )
    return None


_TEMP = re.compile(r"^robocosim-[a-z]+_(\d+)_([A-Za-z0-9.-]*)_")
_swept: list[bool] = []


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9.-]", "", socket.gethostname())


def remove_stale_temp_folders(tmp: str | Path | None = None) -> list[Path]:
    """Remove the extraction folders that processes of this host left when they were killed
    (``robocosim-KIND_PID_HOST_*`` with a dead PID); returns what was removed.

    Parameters
    ----------
    tmp : str or Path, optional
        The folder to look in; None (default) is the system's temporary folder.

    Returns
    -------
    removed : list of Path
        The folders removed (none when the folder cannot be listed).
    """
    root = Path(tmp or tempfile.gettempdir())
    host = _host()
    removed = []
    try:
        entries = list(root.iterdir())
    except OSError:
        return removed
    for d in entries:
        m = _TEMP.match(d.name)
        if m and m.group(2) == host and not pid_alive(int(m.group(1))) and d.is_dir():
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


def temp_folder(kind: str) -> Path:
    """A new folder ``robocosim-KIND_PID_HOST_XXXXXXXX`` in the temp dir, removed at exit.

    Only characters that are safe in a file URI are used: FMUs receive the folder as their
    resource location.

    The first call in a process also removes the folders killed processes left behind.

    Parameters
    ----------
    kind : str
        What the folder holds, lower-case letters (``"fmus"``, ``"ssp"``).

    Returns
    -------
    folder : Path
        The new, empty folder.
    """
    if not _swept:
        _swept.append(True)
        remove_stale_temp_folders()
    d = Path(tempfile.mkdtemp(prefix=f"robocosim-{kind}_{os.getpid()}_{_host()}_"))
    atexit.register(shutil.rmtree, d, True)
    return d
