"""The HRI figures need the ``plots`` extra only when they are drawn: without matplotlib the
module imports, :func:`plot_results` raises the extra's message and writes nothing, and the
command exits 2 with one line and no traceback, before it simulates. matplotlib is made
unavailable the way Python documents (``sys.modules[name] = None``), in a fresh interpreter."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def _without_matplotlib(code: str, cwd: Path) -> subprocess.CompletedProcess:
    prelude = "import sys\nsys.modules['matplotlib'] = None\n"
    return subprocess.run(
        [sys.executable, "-c", prelude + code], cwd=cwd, capture_output=True, text=True,
        timeout=300,
    )  # fmt: skip


def test_plot_results_without_matplotlib_names_the_extra(tmp_path):
    code = (
        "from controllers.monolithic_plots import plot_results\n"
        "from plant.extras import MissingExtraError\n"
        "try:\n"
        "    plot_results({}, 'figures')\n"
        "except MissingExtraError as exc:\n"
        "    print(exc)\n"
        "    sys.exit(3)\n"
    )
    done = _without_matplotlib(code, tmp_path)
    assert done.returncode == 3, done.stderr
    assert "pip install 'robocosim[plots]'" in done.stdout
    assert not (tmp_path / "figures").exists()


def test_the_command_exits_2_before_simulating(tmp_path):
    code = "from controllers.monolithic_plots import main\nsys.exit(main(['figures']))\n"
    done = _without_matplotlib(code, tmp_path)
    assert done.returncode == 2, done.stderr
    assert "pip install 'robocosim[plots]'" in done.stderr
    assert "Traceback" not in done.stderr
    assert "real-time factor" not in done.stdout
    assert not (tmp_path / "figures").exists()
