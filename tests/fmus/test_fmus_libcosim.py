"""A second, independent host: libcosimpy (the Open Simulation Platform's libcosim, C++ with
FMI Library) loads and steps every built FMU; its outputs must agree with fmpy's to 1e-12
(they differ in the last bits: libcosim runs on an integer-nanosecond clock and hands the FMU
its own double times and step sizes), and the Human's must match the closed form of its ODE."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import pytest

from tests.fmus.fmu_helpers import Extracted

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

_LIBCOSIM = textwrap.dedent(
    """
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    fmu, inputs, outputs, steps, h_ns = json.loads(sys.argv[1])
    ex = CosimExecution.from_step_size(step_size=h_ns)
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu, instance_name="i"))
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    for name, value in inputs.items():
        ex.real_initial_value(idx, vr[name], value)
    assert ex.step(steps)
    print("RESULT", json.dumps(obs.last_real_values(idx, [vr[n] for n in outputs])))
    """
)


@pytest.mark.parametrize("name", list(CASES))
def test_libcosim_agrees_with_fmpy(built_fmus, name, tmp_path):
    if name not in built_fmus:
        pytest.skip(f"{name} not built")
    inputs, outputs = CASES[name]
    arg = json.dumps([str(built_fmus[name]), inputs, outputs, STEPS, round(H * 1e9)])
    proc = subprocess.run(
        [sys.executable, "-c", _LIBCOSIM, arg],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert result, proc.stdout[-3000:] + proc.stderr[-3000:]
    via_libcosim = json.loads(result[-1][len("RESULT ") :])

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
