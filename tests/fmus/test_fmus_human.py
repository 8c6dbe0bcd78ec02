"""Human FMU: the Python class in-process, then the built FMU through fmpy's FMU2Slave.

Independent truths: the component the monolithic simulation uses
(plant.blocks.HumanComponent, called directly), the closed form of the linear human
ODE under constant error, and bit-identical replays of saved states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.scenario import TaskTrajectory
from fmus.human_fmu import Human
from fmus.ports import HUMAN, SCENARIO_X0
from fmus.shell import FmuParameterError
from plant.blocks import HumanComponent

H = 0.01
K = {"K_h": [0.1, 0.2, 0.05], "K_f": [1.0, 2.0, 0.5], "K_c": [500.0, 300.0, 800.0]}
F0 = [1.0, -2.0, 0.5]
OUT = ("f", "x_d", "v_d", "a_d")


def x_in(k: int) -> np.ndarray:
    """Deterministic, varying end-effector position [m] at step k."""
    t = k * H
    return np.array(SCENARIO_X0) + np.array([0.02 * math.cos(3 * t), 0.01 * t, -0.01])


def reference(n_steps: int, substeps: int = 4, k=K, f0=F0, amplitude=0.05) -> np.ndarray:
    traj = TaskTrajectory(center=np.array(SCENARIO_X0), amplitude=amplitude)
    comp = HumanComponent(k["K_h"], k["K_f"], k["K_c"], traj, f0=f0, substeps=substeps)
    rows = []
    for j in range(n_steps):
        comp.set_input("x", x_in(j))
        comp.do_step(j * H, H)
        rows.append(np.concatenate([comp.outputs[p] for p in OUT]))
    return np.array(rows)


def scalar_params(k=K, f0=F0, substeps=4, amplitude=0.05) -> dict:
    d = {f"{n}[{i + 1}]": v for n, vals in k.items() for i, v in enumerate(vals)}
    d.update({f"f0[{i + 1}]": v for i, v in enumerate(f0)})
    d["substeps"] = substeps
    d["amplitude"] = amplitude
    return d


# ------------------------------------------------------------------ tier 1: the class in-process
def make_class(amplitude=0.05) -> Human:
    h = Human(instance_name="h", resources=None)
    for n, vals in K.items():
        h.values[n][:] = vals
    h.values["f0"][:] = F0
    h.values["amplitude"][0] = amplitude
    h.enter_initialization_mode()
    h.exit_initialization_mode()
    return h


def run_class(h: Human, k0: int, k1: int) -> np.ndarray:
    rows = []
    for j in range(k0, k1):
        h.values["x"][:] = x_in(j)
        assert h.do_step(j * H, H)
        rows.append(np.concatenate([h.values[p].copy() for p in OUT]))
    return np.array(rows)


def test_class_matches_component():
    assert np.array_equal(run_class(make_class(), 0, 60), reference(60))


def test_class_closed_form_under_constant_error():
    """x_d = c (amplitude 0), x constant: f = f_ss + (f0 - f_ss) exp(-K_f t / K_h)."""
    h = make_class(amplitude=0.0)
    x = np.array(SCENARIO_X0) - np.array([0.01, -0.03, 0.002])
    h.values["x"][:] = x
    for j in range(50):
        assert h.do_step(j * H, H)
    K_h, K_f, K_c = (np.array(K[n]) for n in ("K_h", "K_f", "K_c"))
    f_ss = K_c * (np.array(SCENARIO_X0) - x) / K_f
    exact = f_ss + (np.array(F0) - f_ss) * np.exp(-K_f * 50 * H / K_h)
    np.testing.assert_allclose(h.values["f"], exact, rtol=1e-7)
    np.testing.assert_array_equal(h.values["x_d"], SCENARIO_X0)


def test_class_bad_parameter_names_it():
    h = Human(instance_name="bad", resources=None)
    h.values["K_h"][1] = -0.1
    h.values["substeps"][0] = 0
    h.enter_initialization_mode()
    with pytest.raises(FmuParameterError, match=r"K_h\[2\] = -0.1, expected a finite number > 0"):
        h.exit_initialization_mode()
    text = " ".join(m.msg for m in h.log_queue)
    assert "K_h[2]" in text and "substeps" in text
    assert all(m.category == "logStatusError" for m in h.log_queue)


def test_class_nan_input_is_rejected_and_state_kept():
    h = make_class()
    run_class(h, 0, 3)
    f_before = h.values["f"].copy()
    h.values["x"][2] = math.nan
    assert h.do_step(3 * H, H) is False
    assert "x[3]" in h.log_queue[-1].msg and "t = 0.03" in h.log_queue[-1].msg
    np.testing.assert_array_equal(h.values["f"], f_before)


def test_class_state_serialization_roundtrip_bit_identical():
    h = make_class()
    run_class(h, 0, 5)
    blob = Human._fmu_state_to_bytes(h._get_fmu_state())
    ref = run_class(h, 5, 10)
    g = Human(instance_name="g", resources=None)
    g.enter_initialization_mode()
    g.exit_initialization_mode()  # default parameters: all must come from the state
    g._set_fmu_state(Human._fmu_state_from_bytes(blob))
    assert np.array_equal(run_class(g, 5, 10), ref)


def test_spec_names_match_registered_variables():
    h = Human(instance_name="h", resources=None)
    assert [v.name for v in h.vars.values()] == HUMAN.scalar_names()


# ------------------------------------------------------------------ tier 2: the built FMU (fmpy)
NAMES = [f"{p}[{i + 1}]" for p in OUT for i in range(3)]


def drive(inst, k0: int, k1: int) -> np.ndarray:
    rows = []
    for j in range(k0, k1):
        inst.set({f"x[{i + 1}]": v for i, v in enumerate(x_in(j))})
        assert inst.step(j * H, H) == "ok", inst.messages
        rows.append(inst.get(NAMES))
    return np.array(rows)


def test_fmu_matches_component_step_by_step(human_fmu):
    inst = human_fmu.instance()
    inst.init(scalar_params())
    assert inst.get(["f[1]", "f[2]", "f[3]"]) == F0  # initial output from f0
    got = drive(inst, 0, 80)
    inst.free()
    np.testing.assert_allclose(got, reference(80), rtol=0, atol=1e-12)


def test_fmu_state_get_set_replays_bit_identical(human_fmu):
    inst = human_fmu.instance()
    inst.init(scalar_params())
    drive(inst, 0, 20)
    state = inst.slave.getFMUstate()
    first = drive(inst, 20, 50)
    inst.slave.setFMUstate(state)
    second = drive(inst, 20, 50)
    inst.slave.freeFMUstate(state)
    inst.free()
    assert np.array_equal(first, second)


def test_fmu_serialized_state_restores_into_fresh_instance(human_fmu):
    a = human_fmu.instance("a")
    a.init(scalar_params())
    drive(a, 0, 20)
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    a.slave.freeFMUstate(state)
    ref = drive(a, 20, 40)
    b = human_fmu.instance("b")
    b.init()  # default parameters: everything must come from the state
    restored = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(restored)
    b.slave.freeFMUstate(restored)
    got = drive(b, 20, 40)
    a.free()
    b.free()
    assert np.array_equal(ref, got)


def test_fmu_instances_are_independent(human_fmu):
    other = {"K_h": [0.3, 0.3, 0.3], "K_f": [1.0, 1.0, 1.0], "K_c": [100.0, 100.0, 100.0]}
    a, b = human_fmu.instance("a"), human_fmu.instance("b")
    a.init(scalar_params())
    b.init(scalar_params(other, [0.0, 0.0, 0.0], substeps=2))
    ra, rb = [], []
    for j in range(30):  # interleaved
        ra.append(drive(a, j, j + 1)[0])
        rb.append(drive(b, j, j + 1)[0])
    a.free()
    b.free()
    np.testing.assert_allclose(ra, reference(30), rtol=0, atol=1e-12)
    np.testing.assert_allclose(rb, reference(30, 2, other, [0.0] * 3), rtol=0, atol=1e-12)


def test_fmu_reset_restarts_from_scratch(human_fmu):
    inst = human_fmu.instance()
    inst.init(scalar_params())
    drive(inst, 0, 10)
    inst.slave.reset()
    inst.init(scalar_params())
    got = drive(inst, 0, 10)
    inst.free()
    np.testing.assert_allclose(got, reference(10), rtol=0, atol=1e-12)


def test_fmu_nan_input_is_an_error_with_message(human_fmu):
    inst = human_fmu.instance()
    inst.init(scalar_params())
    drive(inst, 0, 5)
    inst.set({"x[2]": math.nan})
    assert inst.step(5 * H, H) == "error"
    assert any("x[2]" in m and "t = 0.05" in m for _, _, m in inst.messages)
    got = drive(inst, 5, 10)  # valid inputs again: continues from the kept state
    inst.free()
    np.testing.assert_allclose(got, reference(10)[5:], rtol=0, atol=1e-12)


def test_fmu_bad_parameter_is_an_error_naming_it(human_fmu):
    """exitInitializationMode returns fmi2Error (the status layer over pythonfmu, fmus/shell.py)
    after logging the parameter; every doStep is an error repeating it."""
    inst = human_fmu.instance()
    assert inst.init_status({"K_f[3]": -1.0}) == "error"
    errors = [m for s, c, m in inst.messages if c == "logStatusError"]
    assert any("K_f[3] = -1.0, expected a finite number > 0" in m for m in errors), inst.messages
    assert inst.step(0.0, H) == "error"
    assert "K_f[3] = -1.0" in inst.messages[-1][2]
    inst.free()
