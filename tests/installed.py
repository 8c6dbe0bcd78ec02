"""robocosim installed from its wheel into a fresh virtual environment outside the repository.

The wheel is built from the repository's files (tracked or not ignored: a build folder or
egg-info left in the checkout must not slip in) and installed with ``--no-deps`` into a venv
whose only other packages are those of the test environment (a ``.pth`` file names its
site-packages folder: their ``.pth`` files, among them the editable install's finder, are not
run). So the robocosim the venv imports is the wheel's, and its third-party packages need no
download.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Installed:
    """A venv with the wheel installed: its interpreter, its scripts folder, the wheel."""

    python: Path
    bin: Path
    wheel: Path

    def env(self) -> dict[str, str]:
        """An environment for its commands: no PYTHONPATH, the venv's scripts first on PATH."""
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
        env["PATH"] = f"{self.bin}{os.pathsep}{env.get('PATH', '/usr/bin:/bin')}"
        env["OPENBLAS_NUM_THREADS"] = "1"
        return env


def source_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    return [line for line in out.stdout.splitlines() if (ROOT / line).is_file()]


def install_wheel(tmp: Path) -> Installed:
    """Build the wheel into ``tmp`` and install it into the venv ``tmp/venv``."""
    source = tmp / "src"
    for name in source_files():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    dist = tmp / "dist"
    pip = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dist), str(source)]
    subprocess.run(pip, check=True, capture_output=True)
    (wheel,) = dist.glob("robocosim-*.whl")
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    Path(purelib, "test-environment.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = [python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)]
    subprocess.run(install, check=True, capture_output=True, cwd=tmp)
    return Installed(python=python, bin=env_dir / "bin", wheel=wheel)
