"""Derivatives of the native FMUs.

- RobotPlantNative gives the time derivatives of ``x``, ``q``, ``qd`` and ``v``
  (``maxOutputDerivativeOrder`` 1), checked against central finite differences of its own
  trajectory; that of ``qd`` (the forward-dynamics acceleration) also against the change of
  ``qd`` over one tiny step from the same state and inputs.
- HumanNative takes the derivative of ``x`` (``canInterpolateInputs``) and integrates with the
  extrapolated position, so its error on a ramp falls with order 2 in the step, not 1 (against
  a run at a hundredth of the step with the ramp set at every step), also on its moving
  trajectory, whose own ``x_d`` it extrapolates alike (against the closed-form force of a
  constant error rate).
- ImpedanceControllerNative integrates a ramp of ``a_d`` given its derivative exactly (the
  closed form ``x_r = x0 + a0 t^2/2 + j t^3/6``), and its output derivatives are the finite
  differences of its outputs.
- TrajectoryControllerNative's IK follows a reference whose acceleration ramps when given the
  ramp's derivative: its error against a fine run falls far below the held one's.
- Input derivatives are part of the FMU state: restored with it, serialized with it.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.fmus.fmu_helpers import Extracted
from tests.fmus.test_native import native_fmus

pytestmark = pytest.mark.fmu


@pytest.fixture(scope="module")
def fmus():
    wanted = ("RobotPlant", "Human", "ImpedanceController", "TrajectoryController")
    found = {n: Extracted(p) for n, p in native_fmus().items() if n in wanted}
    yield found
    for ex in found.values():
        ex.cleanup()


@pytest.mark.parametrize(
    ("name", "order", "interpolates"),
    [
        ("RobotPlant", 1, False),
        ("Human", 1, True),
        ("ImpedanceController", 1, True),
        ("TrajectoryController", 0, True),
    ],
)
def test_model_descriptions_declare_the_capabilities(fmus, name, order, interpolates):
    cs = fmus[name].md.coSimulation
    assert cs.maxOutputDerivativeOrder == order
    assert cs.canInterpolateInputs == interpolates


def test_plant_output_derivatives_are_the_time_derivatives_of_x_q_qd_and_v(fmus):
    ex = fmus["RobotPlant"]
    inst = ex.instance("der")
    inst.init({"substeps": 4})
    names = [f"x[{i}]" for i in (1, 2, 3)] + [f"q[{j}]" for j in range(1, 7)]
    names += [f"qd[{j}]" for j in range(1, 7)] + [f"v[{i}]" for i in (1, 2, 3)]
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

    with pytest.raises(FMICallException):  # the orientation has no derivative: an error, logged
        inst.slave.getRealOutputDerivatives(inst.vrs(["R_ee[1]"]), [1])
    assert any("R_ee[1]" in m for _, _, m in inst.messages)
    inst.free()


def test_plant_qd_derivative_is_the_acceleration_of_a_tiny_step(fmus):
    """At a moving state with torques applied, dqd/dt equals (qd(t + dt) - qd(t)) / dt over a
    tiny step from there, to O(dt): the model's forward dynamics seen from outside."""
    ex = fmus["RobotPlant"]
    inst = ex.instance("acc")
    inst.init({"substeps": 1, **{f"qd0[{j}]": 0.3 * (-1) ** j for j in range(1, 7)}})
    h = 0.01
    for k in range(5):
        inst.set({f"tau[{j}]": 2.0 * j - 5.0 for j in range(1, 7)} | {"f_ext[3]": -4.0})
        assert inst.step(k * h, h) == "ok"
    qd = [f"qd[{j}]" for j in range(1, 7)]
    acc = np.array(inst.slave.getRealOutputDerivatives(inst.vrs(qd), [1] * 6))
    state = inst.slave.getFMUstate()
    steps = []
    for dt in (1e-6, 5e-7):
        inst.slave.setFMUstate(state)
        before = np.array(inst.get(qd))
        assert inst.step(5 * h, dt) == "ok"
        steps.append((np.array(inst.get(qd)) - before) / dt)
    inst.slave.freeFMUstate(state)
    # forward differences: error c dt; the two step sizes extrapolate it away (Richardson)
    richardson = 2 * steps[1] - steps[0]
    assert np.abs(acc).max() > 1.0
    assert np.max(np.abs(acc - richardson)) < 1e-6 * np.abs(acc).max() + 1e-7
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


#: The IOIC's exploration (it must be > 0) 1e-12 m/s^2: its mark on x_r over a second ~1e-13 m.
NO_EXPLORATION = {f"exploration_amplitude[{a}]": 1e-12 for a in (1, 2, 3)}


def _ioic_on_a_ramp(ex: Extracted, h: float, stop: float, derivative: bool) -> tuple:
    """The reference of the ImpedanceController with its feedback state held at zero
    (x = x_d, v = v_d, f = 0, exploration too small to be seen) and the desired acceleration
    on the ramp a_d = a0 + j t, set at each communication point, with its derivative if asked.
    Returns the times and the rows of (x_r, v_r, a_r) on axis 1 after each step."""
    inst = ex.instance("ioic_ramp")
    inst.init(NO_EXPLORATION)
    a0, j = 0.4, -1.5
    x0 = inst.get(["x_r[1]"])[0]
    ax = ["a_d[1]", "a_d[2]", "a_d[3]"]
    rows, times = [], []
    for k in range(round(stop / h)):
        t = k * h
        inst.set(dict(zip(ax, [a0 + j * t] * 3, strict=True)))
        if derivative:
            inst.slave.setRealInputDerivatives(inst.vrs(ax), [1, 1, 1], [j] * 3)
        assert inst.step(t, h) == "ok"
        times.append(t + h)
        rows.append(inst.get(["x_r[1]", "v_r[1]", "a_r[1]"]))
    inst.free()
    return np.array(times), np.array(rows), x0, a0, j


def test_impedance_controller_integrates_a_ramp_given_its_derivative_exactly(fmus):
    ex = fmus["ImpedanceController"]
    t, rows, x0, a0, j = _ioic_on_a_ramp(ex, 0.01, 0.5, True)
    exact = np.column_stack([x0 + a0 * t**2 / 2 + j * t**3 / 6, a0 * t + j * t**2 / 2, a0 + j * t])
    assert np.max(np.abs(rows - exact)) < 1e-12
    t, held, *_ = _ioic_on_a_ramp(ex, 0.01, 0.5, False)
    assert np.max(np.abs(held[:, 0] - exact[:, 0])) > 1e-5  # held: off by O(h)


def test_impedance_controller_output_derivatives_are_finite_differences(fmus):
    ex = fmus["ImpedanceController"]
    inst = ex.instance("ioic_der")
    inst.init(NO_EXPLORATION)
    names = ["x_r[1]", "v_r[1]", "a_r[1]"]
    h, j, rows, slopes = 1e-3, 2.0, [], []
    for k in range(50):
        t = k * h
        inst.set({"a_d[1]": 0.3 + j * t, "x[1]": 0.01 * t, "v[1]": 0.01})
        inst.slave.setRealInputDerivatives(inst.vrs(["a_d[1]", "x[1]"]), [1, 1], [j, 0.01])
        assert inst.step(t, h) == "ok"
        rows.append(inst.get(names))
        slopes.append(inst.slave.getRealOutputDerivatives(inst.vrs(names), [1, 1, 1]))
    rows, slopes = np.array(rows), np.array(slopes)
    central = (rows[2:] - rows[:-2]) / (2 * h)
    # the central difference's own error is h^2/6 times the third derivative (here |a_r'| < 2)
    assert np.max(np.abs(slopes[1:-1] - central)) < h**2 / 6 * 2.0 + 1e-12
    assert np.abs(slopes[:, 2]).min() > 1.0  # the jerk is there
    inst.free()


def _ntsm_on_a_ramp(ex: Extracted, h: float, stop: float, scale: float | None) -> np.ndarray:
    """The IK state q_ik [rad] of the TrajectoryController at ``stop``, following from its start
    posture the reference whose acceleration ramps, a_r = j t (x_r, v_r, a_r set at each
    communication point from the closed form); the derivative of a_r is set to ``scale j``
    unless ``scale`` is None. q_r is published as q_ik at the start of a step, so one more step
    reads it at ``stop``."""
    from fmus.ports import scenario_x0

    inst = ex.instance("ntsm_ramp")
    inst.init()
    jerk = np.array([0.8, -0.5, 0.6])
    start = np.asarray(scenario_x0(), dtype=float)
    names = {p: [f"{p}[{i}]" for i in (1, 2, 3)] for p in ("x_r", "v_r", "a_r")}
    for k in range(round(stop / h) + 1):
        t = k * h
        ref = {"x_r": start + jerk * t**3 / 6, "v_r": jerk * t**2 / 2, "a_r": jerk * t}
        inst.set({m: v for p, vals in ref.items() for m, v in zip(names[p], vals, strict=True)})
        if scale is not None:
            inst.slave.setRealInputDerivatives(inst.vrs(names["a_r"]), [1, 1, 1],
                                               list(scale * jerk))
        assert inst.step(t, h) == "ok"
    q_ik = np.array(inst.get([f"q_r[{j}]" for j in range(1, 7)]))
    inst.free()
    return q_ik


def test_trajectory_controller_follows_a_ramping_acceleration_given_its_derivative(fmus):
    ex = fmus["TrajectoryController"]
    stop = 0.4
    truth = _ntsm_on_a_ramp(ex, 1e-4, stop, None)
    held = [np.abs(_ntsm_on_a_ramp(ex, h, stop, None) - truth).max() for h in (0.02, 0.01)]
    ramp = [np.abs(_ntsm_on_a_ramp(ex, h, stop, 1.0) - truth).max() for h in (0.02, 0.01)]
    print("held", held, "with derivative", ramp)
    assert held[0] / held[1] > 3.0  # the held acceleration: a local error j h^3, order 2
    assert ramp[1] < 0.05 * held[1]


def test_trajectory_controller_with_zero_derivatives_is_bit_identical(fmus):
    ex = fmus["TrajectoryController"]
    assert np.array_equal(_ntsm_on_a_ramp(ex, 0.01, 0.1, None), _ntsm_on_a_ramp(ex, 0.01, 0.1, 0.0))


def test_input_derivatives_are_part_of_the_fmu_state(fmus):
    """A state taken with derivatives set restores them (into an instance that has none, also
    through serialization): the next step equals that of the instance that kept them."""
    ex = fmus["ImpedanceController"]
    inst = ex.instance("state")
    inst.init(NO_EXPLORATION)
    inst.set({"a_d[1]": 0.2})
    inst.slave.setRealInputDerivatives(inst.vrs(["a_d[1]"]), [1], [3.0])
    state = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(state)
    assert inst.step(0.0, 0.01) == "ok"
    kept = inst.get(["x_r[1]", "v_r[1]", "a_r[1]"])
    inst.set({"a_d[1]": 0.2})  # a value set without a derivative is held: derivative 0
    inst.slave.setFMUstate(state)
    assert inst.step(0.0, 0.01) == "ok"
    assert inst.get(["x_r[1]", "v_r[1]", "a_r[1]"]) == kept
    other = ex.instance("fresh")
    other.init(NO_EXPLORATION)
    restored = other.slave.deSerializeFMUstate(blob)
    other.slave.setFMUstate(restored)
    assert other.step(0.0, 0.01) == "ok"
    assert other.get(["x_r[1]", "v_r[1]", "a_r[1]"]) == kept
    assert kept[2] == pytest.approx(0.2 + 3.0 * 0.01, rel=1e-12)  # a_r = a_d + a_d' h
    for i in (inst, other):
        i.free()


def test_human_output_derivatives_are_the_time_derivatives_of_its_outputs(fmus):
    """x_d, v_d, a_d and f against central differences of the human's own outputs, with its
    input on a smooth path ``x(t) = x_d(t) - 0.01 sin(3 t)`` set with its derivative at every
    step (the force derivative extrapolates the input over the last step)."""
    ex = fmus["Human"]
    inst = ex.instance("outder")
    inst.init({"amplitude": 0.2, "period": 2.0, "ramp": 0.5, "substeps": 4})
    ports = [f"{p}[{i}]" for p in ("x_d", "v_d", "a_d", "f") for i in (1, 2, 3)]
    vr = inst.vrs(ports)
    xs = [f"x[{i}]" for i in (1, 2, 3)]
    h, rows, slopes = 1e-3, [], []
    for k in range(1200):
        t = k * h
        x_d, v_d = np.array(inst.get(ports[:3])), np.array(inst.get(ports[3:6]))
        inst.set(dict(zip(xs, x_d - 0.01 * np.sin(3 * t), strict=True)))
        inst.slave.setRealInputDerivatives(inst.vrs(xs), [1, 1, 1],
                                           list(v_d - 0.03 * np.cos(3 * t)))
        assert inst.step(t, h) == "ok"
        rows.append(inst.get(ports))
        slopes.append(inst.slave.getRealOutputDerivatives(vr, [1] * len(vr)))
    rows, slopes = np.array(rows), np.array(slopes)
    central = (rows[2:] - rows[:-2]) / (2 * h)
    scale = np.abs(slopes[1:-1]).max(axis=0) + 1e-3
    err = np.abs(slopes[1:-1] - central) / scale
    t = h * np.arange(2, len(rows))  # the centre of each difference
    smooth = np.abs(t - 0.5) > 3 * h  # the quintic ramp's jerk jumps where it ends (0.5 s)
    assert np.max(err[smooth]) < 1e-3  # central differences: O(h^2)
    assert np.abs(slopes[-1, 9:]).max() > 0.1  # the force moves
    inst.free()
