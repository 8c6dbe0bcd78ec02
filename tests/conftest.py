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


@pytest.fixture(scope="session")
def installed(tmp_path_factory) -> Installed:
    """robocosim's wheel installed into a fresh venv outside the repository (tests/installed.py)."""
    if shutil.which("git") is None or not (build.ROOT / ".git").exists():
        pytest.skip("not a git checkout: the files of the wheel are unknown")
    return install_wheel(tmp_path_factory.mktemp("installed"))
