"""What README.md says of the extras holds: without an extra's module, the command that needs it
exits 2 with one line naming the extra to install, and no traceback; what it could write before
is written. The module is made unavailable the way Python documents (``sys.modules[name] =
None``: ``import`` raises ImportError and ``importlib.util.find_spec`` finds nothing), in a
fresh interpreter."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from plant.extras import EXTRAS, MissingExtraError, require_extra

ROOT = Path(__file__).resolve().parents[1]


def robocosim_without(module: str, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    code = (
        "import sys\n"
        f"sys.modules[{module!r}] = None\n"
        "from cosim.cli import main\n"
        f"sys.exit(main({args!r}))\n"
    )
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def _check(done: subprocess.CompletedProcess, extra: str) -> None:
    assert done.returncode == 2, done.stderr
    assert f"pip install 'robocosim[{extra}]'" in done.stderr
    assert "Traceback" not in done.stderr


def test_stereo_measurements_need_the_calibration_extra(tmp_path):
    args = ["simulate-measurements", "--robot", "mh_series", "--nominal", "mh_series",
            "--instrument", "stereo", "--q-ref", "0,0.3,0,0,1.2,0", "--poses", "3",
            "--out", str(tmp_path / "stereo.csv")]  # fmt: skip
    _check(robocosim_without("cv2", args, tmp_path), "calibration")
    assert not (tmp_path / "stereo.csv").exists()


def test_sweeps_need_the_sweep_extra(tmp_path):
    sweep = ROOT / "configs" / "sweeps" / "calibration_noise.toml"
    args = ["sweep", str(sweep), "--workers", "1", "--out", str(tmp_path / "sweep")]
    _check(robocosim_without("distributed", args, tmp_path), "sweep")


def test_calibration_plots_need_the_plots_extra_and_the_robot_is_written_first(tmp_path):
    meas = tmp_path / "meas.csv"
    done = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "simulate-measurements", "--robot", "kr5_arc_true",
         "--poses", "30", "--out", str(meas)],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    args = ["calibrate", "--robot", "kr5_arc", "--model", "dh", "--method", "lm",
            "--measurements", str(meas), "--out", str(tmp_path / "cal")]  # fmt: skip
    _check(robocosim_without("matplotlib", args, tmp_path), "plots")
    assert (tmp_path / "cal" / "kr5_arc_calibrated.toml").is_file()


def test_require_extra():
    require_extra("plots", "json", "os.path")  # present: nothing happens
    with pytest.raises(MissingExtraError, match=r"robocosim\[sweep\]") as info:
        require_extra("sweep", "json", "no_such_module_xyz.sub")
    assert info.value.name == "no_such_module_xyz"
    assert isinstance(info.value, ImportError)  # code that catches ImportError still works
    with pytest.raises(ValueError, match="unknown extra"):
        require_extra("gui", "json")
    assert set(EXTRAS) == {"calibration", "sweep", "plots"}


def test_the_extras_are_those_of_pyproject():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"
    ]
    assert set(EXTRAS) <= set(extras)
    assert extras["all"] == ["robocosim[" + ",".join(sorted(EXTRAS, key=list(EXTRAS).index)) + "]"]


def test_poe_stereo_mh_imports_without_the_plots_extra_and_names_it_at_the_first_figure(tmp_path):
    code = (
        "import sys\n"
        "sys.modules['matplotlib'] = None\n"
        "from plant.extras import MissingExtraError\n"
        "import calibration.experiments.poe_stereo_mh as poe_stereo_mh\n"
        "try:\n"
        "    poe_stereo_mh.plt.subplots\n"
        "except MissingExtraError as exc:\n"
        "    print(exc)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    assert "pip install 'robocosim[plots]'" in done.stdout
