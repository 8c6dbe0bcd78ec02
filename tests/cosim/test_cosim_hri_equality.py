"""configs/hri_kr5.toml through the five FMUs equals the monolithic reference simulation.

Both run the same step-wise components with the same sample-and-hold semantics; the FMI plumbing
(ports, value references, state, the master's ordering) must not change a single number. The
tolerance is the issue's 1e-9 relative; what we see is bit-identical (0.0).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from controllers.monolithic import run_monolithic
from controllers.scenario import default_scenario
from cosim.config import config_from_dict
from cosim.master import run
from cosim.validate import validate

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "hri_kr5.toml"
FMU_OF = {
    "disturbance": "JointDisturbance",
    "human": "Human",
    "ioic": "ImpedanceController",
    "ntsm": "TrajectoryController",
    "plant": "RobotPlant",
}

pytestmark = pytest.mark.fmu


def cosim(built_fmus, tmp_path, stop: float, **simulation) -> object:
    data = tomllib.loads(CONFIG.read_text())
    for name, inst in data["instances"].items():
        inst["fmu"] = str(built_fmus[FMU_OF[name]])
    data["simulation"].update(stop=stop, **simulation)
    data["outputs"].pop("variables")  # record every output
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
        cols = [result.column(f"{key}[{i + 1}]") for i in range(ref.shape[1])] \
            if ref.shape[1] > 1 or f"{key}[1]" in result.names else [result.column(key)]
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
