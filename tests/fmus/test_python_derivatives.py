"""Derivatives of the Python FMUs (pythonfmu shells behind the status layer).

pythonfmu's library answers the two derivative calls with "not supported"; the status layer
implements them on the shells' derivative channel (``fmus.shell.DERIVATIVE_VR``). Checked here:
the Python FMUs declare the native ones' capabilities; driven alike with input derivatives set,
their outputs and output derivatives equal the native FMUs' step by step (the native FMUs are
checked against closed forms and finite differences in ``test_native_derivatives.py``); a
derivative the FMU does not take or give is an error naming the variable; the input derivatives
are part of the FMU state.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmus.controller_ports import IMPEDANCE, TRAJECTORY
from fmus.ports import HUMAN, ROBOT_PLANT
from tests.fmus.fmu_helpers import Extracted
from tests.fmus.test_native import _ntsm_inputs, _plant_inputs, names, native_fmus

pytestmark = pytest.mark.fmu

#: Python and native agree to rounding (compiled CasADi on both sides, same operations);
#: ImpedanceController's least squares differ in rounding (docs/fmus/native.md).
TOL = 1e-9

MODELS = {
    "RobotPlant": (ROBOT_PLANT, ("q", "qd", "x", "v"), ("x", "q", "qd", "v")),
    "Human": (HUMAN, ("f", "x_d"), ("f", "x_d", "v_d", "a_d")),
    "ImpedanceController": (
        IMPEDANCE, ("x_r", "v_r", "a_r", "K_d"), ("x_r", "v_r", "a_r", "M_d", "B_d", "K_d")
    ),
    "TrajectoryController": (TRAJECTORY, ("tau", "q_r", "e"), ()),
}


@pytest.fixture(scope="module")
def pairs(built_fmus):
    missing = [n for n in MODELS if n not in built_fmus]
    if missing:
        pytest.skip(f"Python FMUs not built: {missing}")
    native = native_fmus()
    found = {n: (Extracted(native[n]), Extracted(built_fmus[n])) for n in MODELS}
    yield found
    for a, b in found.values():
        a.cleanup()
        b.cleanup()


@pytest.mark.parametrize("name", list(MODELS))
def test_python_fmus_declare_the_native_capabilities(pairs, name):
    native, python = (ex.md.coSimulation for ex in pairs[name])
    assert python.canInterpolateInputs == native.canInterpolateInputs
    assert python.maxOutputDerivativeOrder == native.maxOutputDerivativeOrder


def _inputs(name: str, k: int) -> tuple[dict[str, float], dict[str, float]]:
    """Values and input derivatives at step ``k`` (derivatives only where the FMU takes
    them)."""
    t = 0.01 * k
    if name == "RobotPlant":
        return _plant_inputs(k), {}
    if name == "Human":
        x = {"x[1]": 0.69 + 0.05 * t, "x[2]": 0.01 * np.sin(k), "x[3]": 0.33}
        return x, {"x[1]": 0.05, "x[2]": 0.01 * np.cos(k), "x[3]": -0.02}
    if name == "ImpedanceController":
        values = {f"a_d[{a}]": 0.2 * a + 0.5 * t for a in (1, 2, 3)}
        values |= {f"x[{a}]": 0.01 * t * a for a in (1, 2, 3)} | {"f[1]": 0.5 * np.sin(k)}
        slopes = {f"a_d[{a}]": 0.5 for a in (1, 2, 3)} | {f"x[{a}]": 0.01 * a for a in (1, 2, 3)}
        return values, slopes | {"f[1]": 0.5 * np.cos(k)}
    values = {
        s: float(v)
        for p, arr in _ntsm_inputs(k).items()
        for s, v in zip(names(TRAJECTORY, p), arr, strict=True)
    }
    return values, {f"a_r[{i}]": 0.3 * np.cos(0.2 * k + i) for i in (1, 2, 3)}


@pytest.mark.parametrize("name", list(MODELS))
def test_python_equals_native_with_derivatives(pairs, name):
    spec, outs, derived = MODELS[name]
    native, python = pairs[name]
    a, b, held = native.instance("n"), python.instance("p"), python.instance("held")
    a.init(), b.init(), held.init()
    out = [s for p in outs for s in names(spec, p)]
    der = [s for p in derived for s in names(spec, p)]
    moved = 0.0
    for k in range(12):
        ya, yb = np.array(a.get(out)), np.array(b.get(out))
        assert np.max(np.abs(ya - yb)) <= TOL * (1 + np.abs(ya).max()), (name, k)
        if der and k > 0:
            da = np.array(a.slave.getRealOutputDerivatives(a.vrs(der), [1] * len(der)))
            db = np.array(b.slave.getRealOutputDerivatives(b.vrs(der), [1] * len(der)))
            assert np.max(np.abs(da - db)) <= TOL * (1 + np.abs(da).max()), (name, k)
        values, slopes = _inputs(name, k)
        held.set(values)
        assert held.step(0.01 * k, 0.01) == "ok"
        for inst in (a, b):
            inst.set(values)
            if slopes:
                inst.slave.setRealInputDerivatives(
                    inst.vrs(list(slopes)), [1] * len(slopes), list(slopes.values())
                )
        assert a.step(0.01 * k, 0.01) == "ok" and b.step(0.01 * k, 0.01) == "ok"
        moved = max(moved, np.abs(np.array(a.get(out)) - ya).max())
    assert moved > 0
    if name != "RobotPlant":  # the derivatives were used: values alone give other outputs
        assert np.abs(np.array(held.get(out)) - np.array(b.get(out))).max() > 1e3 * TOL
    a.free(), b.free(), held.free()


def test_a_derivative_the_fmu_does_not_take_or_give_is_an_error(pairs):
    _, python = pairs["RobotPlant"]
    inst = python.instance("refuse")
    inst.init()
    assert inst.step(0.0, 0.01) == "ok"
    with pytest.raises(FMICallException):  # canInterpolateInputs is false
        inst.slave.setRealInputDerivatives(inst.vrs(["tau[1]"]), [1], [1.0])
    with pytest.raises(FMICallException):  # an input has no output derivative
        inst.slave.getRealOutputDerivatives(inst.vrs(["tau[2]"]), [1])
    with pytest.raises(FMICallException):  # order 2 is not given
        inst.slave.getRealOutputDerivatives(inst.vrs(["q[1]"]), [2])
    text = " ".join(m for _, _, m in inst.messages)
    assert "tau[1]" in text and "tau[2]" in text and "order 2" in text
    inst.free()


def test_python_input_derivatives_are_part_of_the_fmu_state(pairs):
    """A state taken with a derivative set restores it, also serialized into a fresh
    instance: the step after the restore equals the step of the instance that kept it."""
    _, python = pairs["ImpedanceController"]
    inst = python.instance("state")
    inst.init()
    inst.set({"a_d[1]": 0.2})
    inst.slave.setRealInputDerivatives(inst.vrs(["a_d[1]"]), [1], [3.0])
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    assert inst.step(0.0, 0.01) == "ok"
    kept = inst.get(["x_r[1]", "v_r[1]", "a_r[1]"])
    inst.set({"a_d[1]": 0.2})  # set without a derivative: held
    assert inst.step(0.01, 0.01) == "ok"
    inst.slave.setFMUstate(state)
    assert inst.step(0.0, 0.01) == "ok"
    assert inst.get(["x_r[1]", "v_r[1]", "a_r[1]"]) == kept
    other = python.instance("fresh")
    other.init()
    other.slave.setFMUstate(other.slave.deSerializeFMUstate(blob))
    assert other.step(0.0, 0.01) == "ok"
    assert other.get(["x_r[1]", "v_r[1]", "a_r[1]"]) == kept
    inst.free(), other.free()
