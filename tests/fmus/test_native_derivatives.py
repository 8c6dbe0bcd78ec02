"""Derivatives of the native FMUs: RobotPlantNative gives the time derivatives of ``x`` and
``q`` (``maxOutputDerivativeOrder`` 1), checked against central finite differences of its own
trajectory; HumanNative takes the derivative of ``x`` (``canInterpolateInputs``) and integrates
with the extrapolated position, so its error on a ramp falls with order 2 in the step, not 1
(against a run at a hundredth of the step with the ramp set at every step), also on its
moving trajectory (against the closed-form force of a constant error rate)."""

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


def _human_behind_its_trajectory(ex: Extracted, h: float, stop: float, slope: bool):
    """The human's force at ``stop`` while the robot runs behind the human's own moving
    trajectory by ``r t`` (``x = x_d(t) - r t``, set at each communication point from the
    human's outputs ``x_d, v_d``, with the derivative ``v_d - r`` when ``slope``)."""
    inst = ex.instance("behind")
    inst.init({"amplitude": 0.2, "period": 2.0, "ramp": 0.5, "substeps": 4})
    r = np.array([0.0, 0.3, -0.2])
    xs, xds, vds = ([f"{p}[{i}]" for i in (1, 2, 3)] for p in ("x", "x_d", "v_d"))
    for k in range(round(stop / h)):
        t = k * h
        x_d, v_d = np.array(inst.get(xds)), np.array(inst.get(vds))
        inst.set(dict(zip(xs, x_d - r * t, strict=True)))
        if slope:
            inst.slave.setRealInputDerivatives(inst.vrs(xs), [1, 1, 1], list(v_d - r))
        assert inst.step(t, h) == "ok"
    f = np.array(inst.get(["f[1]", "f[2]", "f[3]"]))
    inst.free()
    return f, r


def test_human_extrapolates_its_own_trajectory_with_the_input(fmus):
    """Truth in closed form: with ``x_d - x = r t`` the force obeys ``K_h f' + K_f f = K_c r t``
    (f(0) = 0), ``f = (K_c r / K_f) (t - T (1 - exp(-t / T)))``, ``T = K_h / K_f``, whatever
    the trajectory. A human that held its own ``x_d`` while extrapolating ``x`` would perceive
    an extra ``-v_d (t - t_k)``: a first-order error on the moving axes."""
    ex = fmus["Human"]
    stop, K_h, K_f, K_c = 1.0, 0.2, 1.0, 500.0  # the FMU's default human
    T = K_h / K_f
    errors = {}
    for slope in (False, True):
        errs = []
        for h in (0.02, 0.01):
            f, r = _human_behind_its_trajectory(ex, h, stop, slope)
            truth = K_c * r / K_f * (stop - T * (1 - np.exp(-stop / T)))
            errs.append(np.abs(f - truth).max() / np.abs(truth).max())
        errors[slope] = errs
    print("relative force error, held / with derivative:", errors)
    assert errors[False][0] / errors[False][1] == pytest.approx(2.0, rel=0.15)  # order 1
    assert errors[True][0] / errors[True][1] > 3.3  # order 2 on the moving axes too
    assert errors[True][1] < 0.05 * errors[False][1]
