"""configs/hri_kr5.toml through the master (cosim) with native FMUs mixed in (the plant; the
plant, NTSM, human and disturbance): the same results as with the Python FMUs only, to 1e-12,
at every communication point; configs/hri_kr5_native.toml is that last mix with the native
IOIC too (compared with the Python IOIC in tests/fmus/test_native_ioic.py)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from cosim.config.validate import load_and_validate
from cosim.engine.master import run
from fmus.native import build
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu

CONFIG = build.ROOT / "configs" / "hri_kr5.toml"
STOP = 5.0  # past the 4 s learning window: policy iteration and gain blend included


def _config(tmp: Path, native: set[str], algorithm: str) -> Path:
    """hri_kr5.toml with absolute FMU paths; instances in ``native`` use the native FMU."""
    data = tomllib.loads(CONFIG.read_text())
    paths = native_fmus()
    for name, inst in data["instances"].items():
        fmu = (CONFIG.parent / inst["fmu"]).resolve()
        model = {
            "plant": "RobotPlant",
            "ntsm": "TrajectoryController",
            "human": "Human",
            "disturbance": "JointDisturbance",
        }.get(name)
        if name in native:
            fmu = paths[model]
        if not fmu.is_file():
            pytest.skip(f"{fmu} not built (make fmus)")
        inst["fmu"] = str(fmu)
    data["simulation"]["algorithm"] = algorithm
    data.pop("plots", None)
    data["outputs"]["variables"] = [
        "plant.q",
        "plant.qd",
        "plant.x",
        "plant.v",
        "human.f",
        "ioic.x_r",
        "ioic.a_r",
        "ntsm.tau",
        "ntsm.q_r",
        "ntsm.e",
    ]
    path = tmp / f"hri_{algorithm}_{'_'.join(sorted(native)) or 'python'}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.mark.skipif(not CONFIG.is_file(), reason="configs/hri_kr5.toml missing")
@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_mixed_native_and_python_equal_all_python(tmp_path, algorithm):
    results = {}
    mixes = (
        frozenset(),
        frozenset({"plant"}),
        frozenset({"plant", "ntsm", "human", "disturbance"}),
    )
    for native in mixes:
        system = load_and_validate(_config(tmp_path, set(native), algorithm), stop_time=STOP)
        r = run(system)
        assert r.ok, r.error
        results[native] = r
    base = results[frozenset()]
    assert len(base.times) == round(STOP / 0.01) + 1
    assert np.ptp(base.column("plant.q[2]")) > 1e-4  # the robot moved
    assert base.column("ioic.a_r[1]").std() > 0  # the outer loop acts
    for native, r in results.items():
        assert r.names == base.names
        worst = float(np.max(np.abs(r.data - base.data)))
        assert worst <= 1e-12, (sorted(native), worst)


def test_native_config_is_hri_kr5_on_the_native_fmus():
    native = build.ROOT / "configs" / "hri_kr5_native.toml"
    data = tomllib.loads(native.read_text())
    base = tomllib.loads(CONFIG.read_text())
    for inst in base["instances"].values():
        stem = Path(inst["fmu"]).stem
        inst["fmu"] = inst["fmu"].replace(f"{stem}.fmu", f"{stem}Native.fmu")
    assert data == base
