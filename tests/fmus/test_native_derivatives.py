"""Derivatives of the native FMUs: RobotPlantNative gives the time derivatives of ``x`` and
``q`` (``maxOutputDerivativeOrder`` 1), checked against central finite differences of its own
trajectory; HumanNative takes the derivative of ``x`` (``canInterpolateInputs``) and integrates
with the extrapolated position, so its error on a ramp falls with order 2 in the step, not 1
(against a run at a hundredth of the step with the ramp set at every step)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.fmus.fmu_helpers import Extracted
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus():
    found = {n: Extracted(p) for n, p in native_fmus().items() if n in ("RobotPlant", "Human")}
    yield found
    for ex in found.values():
        ex.cleanup()


def test_model_descriptions_declare_the_capabilities(fmus):
    assert fmus["RobotPlant"].md.coSimulation.maxOutputDerivativeOrder == 1
    assert not fmus["RobotPlant"].md.coSimulation.canInterpolateInputs
    assert fmus["Human"].md.coSimulation.canInterpolateInputs
    assert fmus["Human"].md.coSimulation.maxOutputDerivativeOrder == 0


def test_plant_output_derivatives_are_the_time_derivatives_of_x_and_q(fmus):
    ex = fmus["RobotPlant"]
    inst = ex.instance("der")
    inst.init({"substeps": 4})
    names = [f"x[{i}]" for i in (1, 2, 3)] + [f"q[{j}]" for j in range(1, 7)]
    vr = inst.vrs(names)
    h, rows, slopes = 1e-4, [], []
    for k in range(400):  # falling under gravity: x and q accelerate
        assert inst.step(k * h, h) == "ok"
        rows.append(inst.get(names))
        slopes.append(inst.slave.getRealOutputDerivatives(vr, [1] * len(vr)))
    rows, slopes = np.array(rows), np.array(slopes)
    central = (rows[2:] - rows[:-2]) / (2 * h)
    scale = np.abs(slopes[1:-1]).max(axis=0) + 1e-3
    assert np.max(np.abs(slopes[1:-1] - central) / scale) < 1e-5
    assert np.abs(slopes[-1]).max() > 0.1  # it moves
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):  # qd has no derivative here: an error, logged
        inst.slave.getRealOutputDerivatives(inst.vrs(["qd[1]"]), [1])
    assert any("qd[1]" in m for _, _, m in inst.messages)
    inst.free()


def _human_on_a_ramp(ex: Extracted, h: float, stop: float, slope: float | None) -> np.ndarray:
    """The human's force at ``stop`` with its position input on the ramp ``x = x0 + 0.2 t``:
    set at each communication point, with its derivative when ``slope`` is given."""
    inst = ex.instance("ramp")
    inst.init({"amplitude": 0.0})
    x0 = np.array(inst.get(["x_d[1]", "x_d[2]", "x_d[3]"]))
    rate = np.array([0.2, -0.1, 0.05])
    xs = [f"x[{i}]" for i in (1, 2, 3)]
    n = round(stop / h)
    for k in range(n):
        inst.set(dict(zip(xs, x0 + rate * k * h, strict=True)))
        if slope is not None:
            inst.slave.setRealInputDerivatives(inst.vrs(xs), [1, 1, 1], list(rate))
        assert inst.step(k * h, h) == "ok"
    f = np.array(inst.get(["f[1]", "f[2]", "f[3]"]))
    inst.free()
    return f


def test_human_with_the_input_derivative_has_a_second_order_error(fmus):
    ex = fmus["Human"]
    stop = 0.4
    truth = _human_on_a_ramp(ex, 1e-4, stop, None)
    held = [np.abs(_human_on_a_ramp(ex, h, stop, None) - truth).max() for h in (0.02, 0.01)]
    ramp = [np.abs(_human_on_a_ramp(ex, h, stop, 1.0) - truth).max() for h in (0.02, 0.01)]
    print("held", held, "with derivative", ramp)
    assert held[0] / held[1] == pytest.approx(2.0, rel=0.15)  # order 1 with the value held
    assert ramp[0] / ramp[1] > 3.3  # order 2 with the derivative
    assert ramp[1] < 0.05 * held[1]
