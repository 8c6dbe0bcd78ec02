"""The wheel ships every file the installed package reads at run time.

The C sources (the stepping kernel, the FMI status shim, the native FMUs) are compiled from the
installed package on the user's machine, and the robot catalog is read from it, so a wheel that
leaves one out breaks a ``pip install robocosim`` that the editable install of ``make setup``
would never show.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("plant", "controllers", "calibration", "fmus", "cosim")


def tracked_files(*paths: str) -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the tracked files are unknown")
    out = subprocess.run(
        ["git", "ls-files", *paths], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return [line for line in out.stdout.splitlines() if line]


@pytest.mark.slow
def test_the_wheel_ships_every_tracked_package_file(tmp_path):
    # built from a copy of the tracked files: a build folder or egg-info left in the checkout
    # would add files the package data does not declare
    source = tmp_path / "src"
    for name in tracked_files():
        if (ROOT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    dist = tmp_path / "dist"
    pip = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dist), str(source)]
    subprocess.run(pip, check=True, capture_output=True)
    (wheel,) = dist.glob("robocosim-*.whl")
    shipped = set(zipfile.ZipFile(wheel).namelist())
    missing = [f for f in tracked_files(*PACKAGES) if f not in shipped]
    assert not missing, f"tracked files left out of {wheel.name}: {missing}"
    assert any(f.endswith("/LICENSE") for f in shipped)
