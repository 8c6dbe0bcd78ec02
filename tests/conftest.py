"""Session fixtures shared by every test folder."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from hypothesis import settings

from fmus import build
from tests.installed import Installed, install_wheel

# Property tests draw the same examples on every run (CI must not be flaky); set
# HYPOTHESIS_PROFILE=explore to search new examples locally.
settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Model name -> path of an up-to-date built FMU, for every available shell."""
    found, _ = build.available_shells()
    out = tmp_path_factory.mktemp("fmus")
    paths = {}
    for name, info in found.items():
        made = build.ROOT / "build" / "fmus" / f"{name}.fmu"
        if made.is_file() and build.stored_hash(made) == build.source_hash(info):
            shutil.copy2(made, out / made.name)
            paths[name] = out / made.name
        else:
            paths[name], _ = build.build_fmu(info, out)
    return paths


#: Changes a calibration might make to the KR5's DH values (model error of a few mm / mrad).
CALIBRATION_CHANGES = {"a1": 1.5e-3, "d2": -0.8e-3, "alpha3": 2e-3, "theta_offset4": -1e-3,
                       "a3": 0.7e-3, "beta2": 0.5e-3}


@pytest.fixture(scope="session")
def calibrated_kr5(tmp_path_factory) -> Path:
    """A calibrated KR5 robot file (``kr5_arc`` with :data:`CALIBRATION_CHANGES`), written by
    ``plant.catalog.save_robot`` into a temporary folder, as ``robocosim calibrate`` writes
    one."""
    from plant.catalog import load_robot, save_robot
    from plant.robot import kinematic_parameter_names

    nominal = load_robot("kr5_arc")
    p = nominal.kinematic_parameters()
    names = kinematic_parameter_names(nominal.n)
    for name, change in CALIBRATION_CHANGES.items():
        p[names.index(name)] += change
    robot = nominal.with_kinematic_parameters(p, name="kr5_arc_calibrated")
    folder = tmp_path_factory.mktemp("calibration")
    return save_robot(robot, folder / "kr5_arc_calibrated.toml")


@pytest.fixture(scope="session")
def calibrated_kr5_fmus(calibrated_kr5, tmp_path_factory) -> dict[str, Path]:
    """FMU stem -> path of the four FMUs ``robocosim build-fmus --robot`` builds for
    :func:`calibrated_kr5`."""
    from cosim.cli import main

    out = tmp_path_factory.mktemp("calibrated_fmus")
    assert main(["build-fmus", "--robot", str(calibrated_kr5), "--out", str(out)]) == 0
    return {p.stem: p for p in out.glob("*.fmu")}


@pytest.fixture(scope="session")
def installed(tmp_path_factory) -> Installed:
    """robocosim's wheel installed into a fresh venv outside the repository (tests/installed.py)."""
    if shutil.which("git") is None or not (build.ROOT / ".git").exists():
        pytest.skip("not a git checkout: the files of the wheel are unknown")
    return install_wheel(tmp_path_factory.mktemp("installed"))


#: The UR5 shipped as a URDF, and the tip link of its chain.
UR5_URDF, UR5_TIP = build.ROOT / "plant" / "robots" / "ur5.urdf", "tool0"


@pytest.fixture(scope="session")
def ur5_fmus(tmp_path_factory) -> dict[str, Path]:
    """FMU stem -> path of the UR5's four FMUs: those `make fmus` built (build/fmus/ur5/) when
    up to date, else built here."""
    from fmus.robot_fmus import build_robot_fmus, load_robot_file

    out = tmp_path_factory.mktemp("ur5_fmus")
    for made in (build.ROOT / "build" / "fmus" / "ur5").glob("*.fmu"):
        shutil.copy2(made, out / made.name)  # left as they are when up to date
    build_robot_fmus(load_robot_file(UR5_URDF, UR5_TIP), out)
    return {p.stem: p for p in out.glob("*.fmu")}


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config) -> None:
    """End the test process without the interpreter's teardown, once pytest has reported.

    The FMU libraries the tests leave loaded can make the interpreter's teardown abort
    ("corrupted double-linked list", exit 134) after every test has passed, depending on which
    FMUs a run loaded; the command line ends the same way for the same reason
    (:mod:`cosim.cli`): exit handlers run, then ``os._exit``. Every report is written by now.
    """
    import atexit
    import sys

    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(getattr(config, "_robocosim_exitstatus", 0)))


def pytest_sessionfinish(session, exitstatus) -> None:
    """Keep pytest's exit status for :func:`pytest_unconfigure`."""
    session.config._robocosim_exitstatus = exitstatus
