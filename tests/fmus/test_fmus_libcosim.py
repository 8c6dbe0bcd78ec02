"""A second, independent host: libcosimpy (the Open Simulation Platform's libcosim, C++ with
FMI Library) loads and steps every built FMU; its outputs must agree with fmpy's to 1e-12
(they differ in the last bits: libcosim runs on an integer-nanosecond clock and hands the FMU
its own double times and step sizes), and the Human's must match the closed form of its ODE."""

from __future__ import annotations

import math

import pytest

from tests.fmus.fmu_helpers import Extracted, run_libcosim

pytest.importorskip("libcosimpy")

STEPS = 10
H = 0.01
CASES = {
    "Human": (
        {"amplitude": 0.0, "x[1]": 0.6046643914627151, "x[2]": 0.011908616961388151},
        ["f[1]", "f[2]", "f[3]", "x_d[1]"],
    ),
    "RobotPlant": (
        {"tau[2]": 120.0, "tau[3]": 40.0, "f_ext[3]": 5.0},
        ["q[1]", "q[2]", "q[3]", "qd[2]", "x[1]", "x[3]", "v[2]"],
    ),
    "ImpedanceController": ({"f[1]": 1.0, "x[2]": 0.01}, ["a_r[1]", "x_r[2]", "M_d[1]", "phase"]),
    "TrajectoryController": (
        {"q[2]": -1.0, "q[3]": 1.0, "q[5]": 1.0, "x_r[1]": 0.7},
        ["tau[1]", "tau[2]", "q_r[2]", "e[3]"],
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_libcosim_agrees_with_fmpy(built_fmus, name, tmp_path):
    if name not in built_fmus:
        pytest.skip(f"{name} not built")
    inputs, outputs = CASES[name]
    via_libcosim = run_libcosim(built_fmus[name], inputs, outputs, STEPS, H, tmp_path)

    ex = Extracted(built_fmus[name])
    inst = ex.instance()
    inst.slave.setupExperiment(startTime=0.0)
    inst.slave.enterInitializationMode()
    inst.set(inputs)
    inst.slave.exitInitializationMode()
    for k in range(STEPS):
        assert inst.step(k * H, H) == "ok"
    via_fmpy = inst.get(outputs)
    inst.free()
    ex.cleanup()
    assert via_libcosim == pytest.approx(via_fmpy, rel=1e-12, abs=1e-12)
    if name == "Human":  # K_h = 0.2 s, K_f = 1, K_c = 500 N/m, e = (0.1, -0.02, 0) m, x_d = c
        t = STEPS * H
        assert via_fmpy[0] == pytest.approx(500 * 0.1 * (1 - math.exp(-t / 0.2)), rel=1e-8)
        assert via_fmpy[1] == pytest.approx(-500 * 0.02 * (1 - math.exp(-t / 0.2)), rel=1e-8)
