"""Fixtures for the master's tests: small real FMUs built once per session with pythonfmu."""

from __future__ import annotations

import re
import shutil
import zipfile
from pathlib import Path

import pytest

SRC = Path(__file__).parent / "fmu_src"
# FMUs whose outputs change only in doStep: declare that (pythonfmu writes no dependencies,
# which FMI 2.0 reads as "depends on every input").
NO_FEEDTHROUGH = {"Ramp", "Gain", "Lag", "Failer"}
STATEFUL = {"Gain", "GainFT", "Lag"}


def patch_model_description(fmu: Path, no_feedthrough: bool) -> None:
    """Rewrite an FMU's modelDescription.xml in place: outputs get dependencies=""."""
    if not no_feedthrough:
        return
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode("utf-8")
                text = re.sub(
                    r'<Unknown index="(\d+)"\s*/>', r'<Unknown index="\1" dependencies=""/>', text
                )
                data = text.encode("utf-8")
            zout.writestr(item, data)
    shutil.move(tmp, fmu)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """name -> path of the test FMUs (Ramp, Gain, GainFT, Lag, Failer)."""
    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("cosim_fmus")
    paths = {}
    for script in sorted(SRC.glob("*.py")):
        name = script.stem
        opts = {"canGetAndSetFMUstate": True} if name in STATEFUL else {}
        fmu = Path(FmuBuilder.build_FMU(script, dest=out, **opts))
        patch_model_description(fmu, name in NO_FEEDTHROUGH)
        paths[name] = fmu
    return paths


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def cfmus() -> dict[str, Path]:
    """name -> path of the C test FMUs of every kind (``testfmu`` of tests/cosim/c_fmus.py,
    built once, cached in build/test_fmus/)."""
    from tests.cosim.c_fmus import build_all

    if shutil.which("gcc") is None:
        pytest.skip("no C compiler (gcc) for the C test FMUs")
    return build_all()
