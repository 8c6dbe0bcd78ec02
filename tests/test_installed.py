"""What a user who installed the wheel (no clone) can do, as README.md and cosim/examples.py say:
``robocosim --help``, ``robocosim examples DIR``, ``robocosim build-fmus --python`` in DIR,
run a shipped config, run the demo (``--stop-time``: a short version; its native FMUs are the
checkout's: compiling them again takes minutes on a busy machine). Everything runs with the
interpreter of a fresh venv outside the repository whose robocosim is the wheel's
(tests/installed.py).

Truth: the written configs are the repository's, byte for byte; the installed run of
``configs/hri_kr5.toml`` gives the numbers of the same config run from the checkout; the demo's
calibrated robot is closer to the true KR5 than the nominal one, measured with the checkout's
kinematics.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cosim.results.files import read_csv

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build" / "fmus"

PYTHON_FMUS = ("Human", "RobotPlant", "ImpedanceController", "TrajectoryController",
               "JointDisturbance")  # fmt: skip

pytestmark = [
    pytest.mark.fmu,
    pytest.mark.slow,
    pytest.mark.skipif(
        not all((BUILD / f"{n}Native.fmu").is_file() for n in PYTHON_FMUS),
        reason="needs the native FMUs of `make fmus`",
    ),
]


def _run(installed, args: list, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(a) for a in args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=installed.env(),
        timeout=timeout,
    )


def test_help_lists_the_commands(installed, tmp_path):
    proc = _run(installed, [installed.bin / "robocosim", "--help"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    for command in ("run", "compare", "build-fmus", "examples", "calibrate"):
        assert command in proc.stdout


def test_the_demo_without_configs_says_how_to_get_them(installed, tmp_path):
    proc = _run(installed, [installed.python, "-m", "cosim.demo"], tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "robocosim examples DIR" in proc.stderr and "Traceback" not in proc.stderr


def test_examples_fmus_a_shipped_config_and_the_demo_from_the_wheel(installed, tmp_path):
    work = tmp_path / "work"
    proc = _run(installed, [installed.bin / "robocosim", "examples", work], tmp_path)
    assert proc.returncode == 0, proc.stderr
    configs = work / "configs"
    shipped = sorted(p.relative_to(configs) for p in configs.rglob("*.toml"))
    assert shipped == sorted(
        p.relative_to(ROOT / "configs") for p in ROOT.glob("configs/**/*.toml")
    )
    for rel in shipped:
        assert (work / "configs" / rel).read_bytes() == (ROOT / "configs" / rel).read_bytes()
    again = _run(installed, [installed.bin / "robocosim", "examples", work], tmp_path)
    assert again.returncode == 2 and "--force" in again.stderr  # nothing is overwritten

    fmus = work / "build" / "fmus"
    proc = _run(installed, [installed.bin / "robocosim", "build-fmus", "--python"], work)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in PYTHON_FMUS:
        assert f"built build/fmus/{name}.fmu" in proc.stdout
        assert (fmus / f"{name}.fmu").is_file()
    # the native FMUs of hri_kr5_native.toml (the demo's main run): the checkout's, which
    # `make fmus` built from the same C sources (compiling them again takes minutes here)
    for name in PYTHON_FMUS:
        shutil.copy2(BUILD / f"{name}Native.fmu", fmus / f"{name}Native.fmu")

    run = [installed.bin / "robocosim", "run", "configs/hri_kr5.toml", "--stop-time", "0.05"]
    proc = _run(installed, [*run, "--out", "out/hri"], work)
    assert proc.returncode == 0, proc.stderr
    names, _, times, data = read_csv(work / "out" / "hri" / "results.csv")
    assert times[-1] == 0.05 and "plant.q[1]" in names
    if all((BUILD / f"{n}.fmu").is_file() for n in PYTHON_FMUS):
        from cosim.config.validate import load_and_validate
        from cosim.engine.master import run as run_system

        system = load_and_validate(ROOT / "configs" / "hri_kr5.toml", stop_time=0.05)
        reference = run_system(system)
        assert reference.ok, reference.error
        for j, name in enumerate(names):
            assert np.array_equal(data[:, j], reference.column(name)), name

    demo = [installed.python, "-m", "cosim.demo", "--stop-time", "0.2", "--poses", "30"]
    proc = _run(installed, demo, work)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = (work / "out" / "demo" / "report.md").read_text()
    run_lines = [line for line in report.partition("## Runs")[2].splitlines()
                 if line.startswith("- ")]
    # Three calibration-chain runs, the Python-FMU twin, and held / derivatives / 1 ms.
    assert len(run_lines) == 7, run_lines
    assert all(": ok, real-time factor" in line for line in run_lines), run_lines
    assert "configs/hri_kr5_native.toml" in report
    from plant.catalog import load_robot

    truth, nominal = load_robot("kr5_arc_true"), load_robot("kr5_arc")
    calibrated = load_robot(work / "out" / "demo" / "calibration" / "kr5_arc_calibrated.toml")
    q = truth.random_configurations(100, np.random.default_rng(3), margin=0.1)

    def rms(model):
        from cosim.demo import tool_position

        err = np.linalg.norm(tool_position(model, q) - tool_position(truth, q), axis=1)
        return float(np.sqrt(np.mean(err**2)))

    assert rms(calibrated) < rms(nominal) / 10


USER_SCRIPT = '''
import json, subprocess, sys, sysconfig
from pathlib import Path

import fmpy

import cosim
import plant
from plant.catalog import load_robot

load_robot("kr5_arc")
worker = subprocess.run(  # a worker: a process of its own, importing the sweep runner by name
    [sys.executable, "-c",
     "import json, plant, cosim.sweep.runs as r; "
     "print(json.dumps([r.__file__, plant.__file__]))"],
    capture_output=True, text=True, check=True,
)
rows = {}
for fmu in sys.argv[1:]:  # two Python FMUs, one after the other, in this process
    rows[Path(fmu).stem] = len(fmpy.simulate_fmu(fmu, stop_time=0.05, output_interval=0.01))
print(json.dumps({
    "site": sysconfig.get_paths()["purelib"],
    "script": [cosim.__file__, plant.__file__, sys.modules["plant.catalog"].__file__],
    "worker": json.loads(worker.stdout),
    "rows": rows,
    "fmu_code": {m: sys.modules[m].__file__ for m in sys.modules
                 if m.startswith("robocosim_") and m.endswith(".fmus.ports")},
    "plant_after": sys.modules["plant"].__file__,
}))
'''


def test_a_script_a_worker_and_an_fmu_host_import_the_same_installed_names(installed, tmp_path):
    """docs/architecture.md, "Installed names": a user script and a worker import ``cosim`` and
    ``plant`` by those names from the venv's site-packages; two Python FMUs simulated in the
    script's process (the pair that collided with the installed names) run, each from its own
    copy under its own name, and leave the installed ``plant`` in place."""
    import json

    fmus = [BUILD / "JointDisturbance.fmu", BUILD / "Human.fmu"]
    if not all(f.is_file() for f in fmus):
        pytest.skip("needs the Python FMUs of `make fmus`")
    script = tmp_path / "user.py"
    script.write_text(USER_SCRIPT)
    proc = _run(installed, [installed.python, script, *fmus], tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    site = Path(seen["site"]).resolve()
    for file in [*seen["script"], *seen["worker"], seen["plant_after"]]:
        assert Path(file).resolve().is_relative_to(site), file
    assert seen["rows"] == {"JointDisturbance": 6, "Human": 6}
    code = seen["fmu_code"]
    assert sorted(m.split("_")[1] for m in code) == ["human", "jointdisturbance"], code
    for file in code.values():
        assert not Path(file).resolve().is_relative_to(site), file
