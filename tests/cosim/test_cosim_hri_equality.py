"""configs/hri_kr5.toml (10 ms) and configs/hri_kr5_1ms.toml (1 ms) through the five FMUs equal
the monolithic reference simulation.

Both run the same step-wise components with the same sample-and-hold semantics and the same
compiled CasADi libraries (plant.compiled; the FMUs ship the files the reference loads); the FMI
plumbing (ports, value references, state, the master's ordering) must not change a single
number. The tolerance is the issue's 1e-9 relative; what we see is bit-identical (0.0).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from controllers.monolithic import run_monolithic
from controllers.scenario import default_scenario
from cosim.config.schema import config_from_dict
from cosim.config.validate import validate
from cosim.engine.master import run

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
CONFIG = CONFIGS / "hri_kr5.toml"
CONFIG_1MS = CONFIGS / "hri_kr5_1ms.toml"
FMU_OF = {
    "disturbance": "JointDisturbance",
    "human": "Human",
    "ioic": "ImpedanceController",
    "ntsm": "TrajectoryController",
    "plant": "RobotPlant",
}

pytestmark = pytest.mark.fmu


def cosim(built_fmus, tmp_path, stop: float, config: Path = CONFIG, **simulation) -> object:
    data = tomllib.loads(config.read_text())
    for name, inst in data["instances"].items():
        inst["fmu"] = str(built_fmus[FMU_OF[name]])
    data["simulation"].update(stop=stop, **simulation)
    data["outputs"].pop("variables")  # record every output
    data["outputs"]["interval"] = data["simulation"]["step"]  # at every communication point
    path = tmp_path / "hri.toml"
    path.write_text(tomli_w.dumps(data))
    cfg, problems = config_from_dict(data, path)
    problems.raise_if_errors()
    result = run(validate(cfg, problems))
    assert result.ok, result.error
    return result


def compare(result, mono) -> float:
    worst = 0.0
    compared = 0
    for key, ref in mono.items():
        if key in ("time", "meta", "ioic.gain"):
            continue
        cols = (
            [result.column(f"{key}[{i + 1}]") for i in range(ref.shape[1])]
            if ref.shape[1] > 1 or f"{key}[1]" in result.names
            else [result.column(key)]
        )
        got = np.stack(cols, axis=1)
        scale = max(np.abs(ref).max(), 1e-300)
        worst = max(worst, np.abs(got - ref).max() / scale)
        compared += 1
    assert compared >= 15
    return worst


def test_hri_kr5_jacobi_equals_monolithic_through_learning_and_blend(built_fmus, tmp_path):
    stop = 7.0  # learning ends at 4 s, the blend at 5 s: every IOIC phase is crossed
    result = cosim(built_fmus, tmp_path, stop)
    mono = run_monolithic(default_scenario(0.01, stop), "jacobi", stop)
    np.testing.assert_array_equal(result.times, mono["time"])
    assert compare(result, mono) <= 1e-9


def test_hri_kr5_gauss_seidel_equals_monolithic(built_fmus, tmp_path):
    stop = 1.0
    order = ["disturbance", "human", "ioic", "ntsm", "plant"]
    result = cosim(built_fmus, tmp_path, stop, algorithm="gauss-seidel", order=order)
    mono = run_monolithic(default_scenario(0.01, stop), "gauss-seidel", stop)
    assert compare(result, mono) <= 1e-9


def test_hri_kr5_1ms_config_equals_monolithic_at_1ms(built_fmus, tmp_path):
    """The 1 ms config sets what default_scenario(step=0.001) changes (NTSM gains, RK4
    substeps). Bit-identical is demanded here, not just the contract's 1e-9: at 1 ms a wrong
    substep count (2 instead of 1) moves the results by only ~1e-11 relative in 0.3 s."""
    stop = 0.3
    result = cosim(built_fmus, tmp_path, stop, CONFIG_1MS)
    mono = run_monolithic(default_scenario(0.001, stop), "jacobi", stop)
    np.testing.assert_array_equal(result.times, mono["time"])
    assert compare(result, mono) == 0.0
