"""The native FMUs on other machines and in other hosts: binaries that need nothing newer than
glibc 2.17 and nothing but libc/libm; ``sources/`` (the files ``<SourceFiles>`` lists) that a
host can compile on its own into a library giving the same numbers; the time a host passes
checked against the instance's own time; a host that accumulates time (``t += h``) getting the
numbers of one that counts steps; the status inquiries."""

from __future__ import annotations

import concurrent.futures
import ctypes
import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

from fmus.native import build
from fmus.native.models import MODELS
from tests.fmus.fmu_helpers import Extracted, compile_exit_host
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not available")
    return path


@pytest.fixture(scope="module")
def extracted():
    found = {name: Extracted(path) for name, path in native_fmus().items()}
    yield found
    for ex in found.values():
        ex.cleanup()


def _library(ex: Extracted) -> Path:
    return Path(ex.dir) / "binaries" / "linux64" / f"{ex.md.coSimulation.modelIdentifier}.so"


# ------------------------------------------------------------------------ portable binaries
@pytest.mark.parametrize("name", list(MODELS))
def test_binary_needs_glibc_2_17_and_only_libc_and_libm(extracted, name):
    so = _library(extracted[name])
    dynsym = subprocess.run(
        [_tool("objdump"), "-T", str(so)], capture_output=True, text=True, check=True
    ).stdout
    versions = {
        (int(major), int(minor), symbol)
        for major, minor, symbol in re.findall(r"GLIBC_(\d+)\.(\d+)\S*\)?\s+(\S+)$", dynsym, re.M)
    }
    assert versions, dynsym[:2000]
    too_new = sorted((f"{a}.{b}", s) for a, b, s in versions if (a, b) > (2, 17))
    assert not too_new, f"symbols newer than glibc 2.17: {too_new}"
    assert any(s == "pow" for *_, s in versions) or name != "TrajectoryController"
    dynamic = subprocess.run(
        [_tool("objdump"), "-p", str(so)], capture_output=True, text=True, check=True
    ).stdout
    needed = set(re.findall(r"NEEDED\s+(\S+)", dynamic))
    assert needed == {"libc.so.6", "libm.so.6"}, needed


# ------------------------------------------------------------------------ sources
def _source_files(ex: Extracted) -> list[str]:
    root = ET.parse(Path(ex.dir) / "modelDescription.xml").getroot()
    return [f.get("name") for f in root.find("CoSimulation").find("SourceFiles")]


def _compile_from_sources(ex: Extracted, out: Path) -> Path:
    """What a host does: compile every listed file of ``sources/`` with its own FMI headers
    (fmpy's) and flags into one shared library; replaces the FMU's binary. The files are
    compiled one per CPU at a time, the largest first (``make -j``), then linked."""
    src = Path(ex.dir) / "sources"
    files = sorted(_source_files(ex), key=lambda f: -(src / f).stat().st_size)
    cc = build.compiler()
    flags = ["-fPIC", "-O1", "-std=c99", "-I", str(src), "-I", str(build.fmi_headers())]

    def compile_one(name: str) -> Path:
        obj = out / f"{Path(name).stem}.o"
        cmd = [cc, *flags, "-c", str(src / name), "-o", str(obj)]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1200)
        assert proc.returncode == 0, proc.stderr[-3000:]
        return obj

    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        objects = list(pool.map(compile_one, files))
    lib = out / "lib.so"
    cmd = [cc, "-shared", *map(str, objects), "-o", str(lib), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    shutil.copy2(lib, _library(ex))
    return lib


def _run_steps(ex: Extracted, outs: list[str], steps: int = 60, h: float = 0.01) -> list[float]:
    inst = ex.instance("src")
    inst.init()
    for k in range(steps):
        assert inst.step(k * h, h) == "ok"
    got = inst.get(outs)
    inst.free()
    return got


def _outputs(ex: Extracted) -> list[str]:
    return [v.name for v in ex.md.modelVariables if v.causality == "output"]


@pytest.mark.parametrize("name", list(MODELS))
def test_source_files_are_the_c_files_of_sources(extracted, name):
    ex = extracted[name]
    listed = _source_files(ex)
    with zipfile.ZipFile(native_fmus()[name]) as z:
        shipped = {Path(n).name for n in z.namelist() if n.startswith("sources/")}
    assert sorted(listed) == sorted(f for f in shipped if f.endswith(".c"))
    assert MODELS[name].source in listed and "fmi2_wrapper.c" in listed


@pytest.mark.parametrize(
    "name",
    [
        "Human",
        "JointDisturbance",
        "ImpedanceController",
        pytest.param("RobotPlant", marks=pytest.mark.slow),
        pytest.param("TrajectoryController", marks=pytest.mark.slow),
    ],
)
def test_library_compiled_from_sources_alone_gives_the_same_numbers(name, tmp_path):
    shipped = Extracted(native_fmus()[name])
    outs = _outputs(shipped)
    want = _run_steps(shipped, outs)
    shipped.cleanup()
    rebuilt = Extracted(native_fmus()[name])
    _compile_from_sources(rebuilt, tmp_path)
    got = _run_steps(rebuilt, outs)
    rebuilt.cleanup()
    assert any(v != 0.0 for v in want)
    # other flags (-O1, default visibility), the same IEEE operations: the same bits
    assert got == want


# ------------------------------------------------------------------------ time
@pytest.fixture(scope="module")
def exit_host(tmp_path_factory) -> Path:
    return compile_exit_host(tmp_path_factory.mktemp("exit_host") / "exit_host")


def _host_result(exe: Path, ex: Extracted, outs, steps: int, h: float, mode: str) -> list[float]:
    args = [str(exe), ex.dir, ex.md.coSimulation.modelIdentifier, ex.md.guid, str(steps)]
    args += [repr(h), mode, ",".join(str(ex.vr[n]) for n in outs)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT")][-1]
    return [float(v) for v in line.split()[1:]]


@pytest.mark.parametrize("name", ["Human", "JointDisturbance", "RobotPlant"])
def test_accumulated_time_gives_the_numbers_of_counted_time(exit_host, extracted, name):
    ex = extracted[name]
    outs = _outputs(ex)
    steps, h = 700, 0.01
    t_sum = 0.0
    for _ in range(steps):
        t_sum += h
    assert t_sum != steps * h  # the two hosts do pass different times
    counted = _host_result(exit_host, ex, outs, steps, h, "count")
    summed = _host_result(exit_host, ex, outs, steps, h, "sum")
    assert summed == counted
    assert counted == _run_steps(ex, outs, steps, h)  # fmpy's integer-counted time
    assert any(v != 0.0 for v in counted)


def test_do_step_at_a_wrong_time_is_an_error_and_changes_nothing(extracted):
    ex = extracted["Human"]
    a = ex.instance("time")
    a.init()
    for k in range(3):
        assert a.step(0.01 * k, 0.01) == "ok"
    before = a.get(_outputs(ex))
    assert a.step(0.05, 0.01) == "error"  # the instance is at 0.03 s
    assert any("currentCommunicationPoint = 0.05" in m and "0.03" in m for _, _, m in a.messages)
    assert a.get(_outputs(ex)) == before
    assert a.step(0.03 + 1e-12, 0.01) == "ok"  # within the tolerance (1e-6 of the step)
    a.free()


def test_status_inquiries(extracted):
    from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

    ex = extracted["JointDisturbance"]
    a = ex.instance("status")
    a.init()
    for k in range(4):
        assert a.step(0.01 * k, 0.01) == "ok"
    s = a.slave
    real = ctypes.c_double(-1.0)
    s.fmi2GetRealStatus(s.component, fmi2LastSuccessfulTime, ctypes.byref(real))
    assert real.value == pytest.approx(0.04, abs=1e-15)
    flag = ctypes.c_int(7)
    s.fmi2GetBooleanStatus(s.component, fmi2Terminated, ctypes.byref(flag))
    assert flag.value == 0
    from fmpy.fmi1 import FMICallException

    status = ctypes.c_int(0)
    n_before = len(a.messages)
    with pytest.raises(FMICallException) as failed:
        s.fmi2GetStatus(s.component, 0, ctypes.byref(status))
    assert failed.value.status == 3  # fmi2Error, and logged as an error
    level, category, text = a.messages[n_before]
    assert (level, category) == ("error", "logStatusError") and "fmi2GetStatus" in text
    a.free()
