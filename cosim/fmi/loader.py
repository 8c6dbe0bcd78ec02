"""FMUs extracted once per process, and opened as the instance class of their FMI version.

:func:`extracted` unzips an FMU (checked against the limits of :mod:`cosim.fmi.archive`) into
a temporary folder of this process; :func:`fmu_component` opens it as a
:class:`cosim.fmi.components.FmuComponent` (FMI 2.0) or :class:`cosim.fmi.fmi3.Fmu3Component`
(FMI 3.0), not yet instantiated.

Examples
--------
An archive is extracted once per process (a second call gives the same folder):

>>> import tempfile, zipfile
>>> from pathlib import Path
>>> fmu = Path(tempfile.mkdtemp()) / "Empty.fmu"
>>> with zipfile.ZipFile(fmu, "w") as archive:
...     archive.writestr("modelDescription.xml", "<fmiModelDescription/>")
>>> folder = extracted(fmu)
>>> sorted(p.name for p in Path(folder).iterdir()), extracted(fmu) == folder
(['modelDescription.xml'], True)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cosim.fmi.components import FmiInstance, FmuComponent

_EXTRACTED: dict[tuple[str, int, int], str] = {}
_ROOT: list[str] = []


def extracted(fmu: Path) -> str:
    """The FMU unzipped once per process (keyed by path, size and mtime), removed at exit.

    Kept for the whole process on purpose: Python FMUs (pythonfmu) import their module into the
    host interpreter, so a later run in the same process still uses the first extraction. The
    archive is checked against the limits of :mod:`cosim.fmi.archive` before anything is extracted
    (:class:`cosim.fmi.archive.ArchiveError` otherwise).

    Parameters
    ----------
    fmu : Path
        The ``.fmu`` file.

    Returns
    -------
    folder : str
        The folder it was extracted into (inside a temporary folder of this process).

    Raises
    ------
    ArchiveError
        When the archive breaks a limit of :mod:`cosim.fmi.archive` or is not a valid zip.
    """
    from cosim.fmi.archive import extract, temp_folder

    st = fmu.stat()
    key = (str(fmu.resolve()), st.st_size, st.st_mtime_ns)
    if key not in _EXTRACTED:
        if not _ROOT:
            _ROOT.append(str(temp_folder("fmus")))
        target = Path(_ROOT[0]) / f"{len(_EXTRACTED)}_{fmu.stem}"
        _EXTRACTED[key] = str(extract(fmu, target))
    return _EXTRACTED[key]


def fmu_component(name: str, info: Any, unzip_dir: str, fmu: Path) -> FmiInstance:
    """An FMU instance of the FMI version its description says (not yet instantiated).

    Parameters
    ----------
    name : str
        The instance name.
    info : cosim.fmi.components.ComponentInfo
        The FMU's static description.
    unzip_dir : str
        The extracted FMU (:func:`extracted`).
    fmu : Path
        The ``.fmu`` file (for messages).

    Returns
    -------
    component : cosim.fmi.components.FmiInstance
        A :class:`cosim.fmi.components.FmuComponent` (FMI 2.0) or
        :class:`cosim.fmi.fmi3.Fmu3Component` (FMI 3.0).
    """
    if info.fmi_version == "3.0":
        from cosim.fmi.fmi3 import Fmu3Component

        return Fmu3Component(name, info, unzip_dir, fmu)
    return FmuComponent(name, info, unzip_dir, fmu)
