"""plant.compiled (C code generation + gcc + casadi.external, cached) and the speed paths of the
FMU shells, against independent truth: CasADi's own virtual machine evaluating the same
function (bit for bit), the slow generic pythonfmu accessors, and the built FMUs' own logs (that
they run the shipped libraries, not a fallback).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from controllers.components import buffered_trajectory, task_trajectory_function
from controllers.scenario import default_scenario
from fmus.human_fmu import Human
from plant import compiled
from plant.blocks import (
    HumanComponent,
    PlantComponent,
    human_step_function,
    plant_output_function,
)
from plant.catalog import load_robot
from tests.fmus.fmu_helpers import Extracted

needs_cc = pytest.mark.skipif(
    compiled.compiler() is None or compiled.library_suffix() is None,
    reason="no C compiler / not Linux",
)


def _toy(scale: float) -> ca.Function:
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    y = ca.vertcat(ca.sin(x[0]) * p, x[1] ** 3 / (1 + x[2] ** 2), ca.fmax(x[2], scale) * scale)
    return ca.Function("toy", [x, p], [y])


def _eval(fn: ca.Function, args: list[np.ndarray]) -> list[np.ndarray]:
    b = compiled.BufferedCall(fn)
    for a, v in zip(b.args, args, strict=True):
        a[:] = v
    b()
    return [r.copy() for r in b.res]


@needs_cc
@pytest.mark.parametrize(
    "make",
    [lambda: human_step_function(4), lambda: plant_output_function(6), task_trajectory_function],
)
def test_compiled_equals_casadi_vm_bit_for_bit(make):
    fn = make()
    lib = compiled.compiled(fn)
    assert lib.class_name() == "External" and lib.name() == fn.name()
    rng = np.random.default_rng(7)
    for _ in range(50):
        args = [rng.uniform(-2.0, 2.0, fn.nnz_in(i)) for i in range(fn.n_in())]
        for a, b in zip(_eval(fn, args), _eval(lib, args), strict=True):
            assert np.array_equal(a, b)


@needs_cc
def test_cache_is_keyed_by_the_function_and_survives_processes(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOCOSIM_CACHE", str(tmp_path))
    a, b = _toy(0.5), _toy(0.25)  # same name, different equations
    pa, pb = compiled.library_path(a), compiled.library_path(b)
    assert pa != pb and pa.parent == tmp_path and pa.name.startswith("toy_")
    assert compiled.library_path(_toy(0.5)) == pa  # rebuilt symbolically: the same key
    la, lb = compiled.compiled_all([a, b])
    assert pa.is_file() and pb.is_file()
    x = [np.array([0.3, -1.2, 0.1]), np.array([2.0])]
    assert _eval(la, x)[0][2] == pytest.approx(0.25)  # fmax(0.1, 0.5) * 0.5
    assert _eval(lb, x)[0][2] == pytest.approx(0.0625)
    assert compiled.compiled(a, build=False) is la  # loaded once per process


def test_without_compiler_the_function_itself_is_returned(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOCOSIM_CACHE", str(tmp_path))
    monkeypatch.setenv("ROBOCOSIM_NO_COMPILE", "1")
    fn = _toy(2.0)
    assert compiled.compiled(fn) is fn
    assert not any(tmp_path.iterdir())
    monkeypatch.delenv("ROBOCOSIM_NO_COMPILE")
    monkeypatch.setenv("CC", "no-such-compiler-rcs")
    monkeypatch.setenv("PATH", str(tmp_path))  # neither gcc nor cc to be found
    assert compiled.compiler() is None
    assert compiled.compiled(fn) is fn
    with pytest.raises(RuntimeError, match="no C compiler.*'toy'"):
        compiled.cached_library(fn)


def test_component_rejects_a_prebuilt_function_of_the_wrong_shape():
    robot = load_robot("kr5_arc")
    with pytest.raises(ValueError, match="plant step: pre-built function 'plant_output'"):
        PlantComponent(robot, np.zeros(6), step_fn=plant_output_function(6))
    with pytest.raises(ValueError, match="human step"):
        HumanComponent(1.0, 1.0, 1.0, default_scenario().trajectory, step_fn=_toy(1.0))


# ------------------------------------------------------------------ shell speed paths
def _human() -> Human:
    h = Human(instance_name="h", resources=None)
    h.enter_initialization_mode()
    h.exit_initialization_mode()
    return h


def test_shell_get_set_real_fast_path_equals_generic_accessors():
    h = _human()
    vr = {v.name: ref for ref, v in h.vars.items()}
    ins = ["x[3]", "x[1]", "x[2]"]
    h.set_real([vr[n] for n in ins], [0.1, 0.2, 0.3])
    assert h.values["x"].tolist() == [0.2, 0.3, 0.1]
    assert h.do_step(0.0, 0.01)
    outs = ["a_d[2]", "f[1]", "x_d[3]", "f[3]", "v_d[1]"]
    fast = h.get_real([vr[n] for n in outs])
    generic = [float(h.vars[vr[n]].getter()) for n in outs]
    assert fast == generic
    assert h.get_real([vr["K_c[2]"], vr["f[2]"]]) == [500.0, h.values["f"][1]]  # mixed: generic
    with pytest.raises(TypeError, match="not of type Real"):
        h.get_real([vr["substeps"]])


def test_shell_finite_checks_accept_large_values_and_name_the_bad_one():
    """The NaN/inf checks are one sum over all inputs (outputs): large finite values pass
    (inputs of 1e200 m, outputs of ~1e203 N), a NaN or inf is named."""
    h = _human()
    h.values["x"][:] = [1e200, 0.0, 0.0]
    assert h.do_step(0.0, 0.01), [m.msg for m in h.log_queue]
    assert math.isfinite(h.values["f"][0]) and abs(h.values["f"][0]) > 1e200
    h.values["x"][1] = math.nan
    assert not h.do_step(0.01, 0.01)
    assert "input x[2] is not finite at t = 0.01 s" in h.log_queue[-1].msg
    comp = HumanComponent(1.0, 1.0, 1.0, default_scenario().trajectory)
    comp.set_input("x", [1e200, -1e200, 1e200])
    comp.do_step(0.0, 0.01)
    comp.inputs["x"][2] = math.inf
    with pytest.raises(ValueError, match=r"human\.x at t = 0\.01 s is not finite"):
        comp.do_step(0.01, 0.01)


def test_shell_rejected_step_stops_the_instance_until_a_state_is_restored():
    """No automatic rollback (fmus/shell.py): a step whose outputs come out non-finite is
    reported naming the output and the time; the instance then discards every step until an
    earlier FMU state is restored, after which it continues exactly as before."""
    h = _human()
    saved = h._get_fmu_state()
    h.values["x"][:] = [1e308, -1e308, 1e308]  # finite inputs, the force overflows to inf
    assert not h.do_step(0.0, 0.01)
    messages = [m.msg for m in h.log_queue]
    assert any("output f became non-finite" in m and "t = 0 s" in m for m in messages), messages
    assert not h.do_step(0.01, 0.01)
    assert "a step failed" in h.log_queue[-1].msg
    h._set_fmu_state(saved)
    assert h.do_step(0.0, 0.01)
    assert all(math.isfinite(v) for v in h.values["f"])


# ------------------------------------------------------------------ built FMUs load their libraries
@pytest.mark.fmu
@pytest.mark.parametrize(
    ("name", "params", "needle"),
    [
        ("RobotPlant", {"substeps": 4}, "plant step (4 substeps) so"),
        ("RobotPlant", {"substeps": 1}, "plant step (1 substeps) so"),
        ("Human", {"substeps": 1}, "human step (1 substeps) so"),
        ("TrajectoryController", {}, "trajectory step (2 IK substeps) so"),
    ],
)
def test_built_fmus_run_the_shipped_compiled_functions(built_fmus, name, params, needle):
    if compiled.library_suffix() is None:
        pytest.skip("libraries are shipped on Linux only")
    ex = Extracted(built_fmus[name])
    inst = ex.instance()
    inst.init(params)
    logged = [m for _, c, m in inst.messages if c == "logParameters"]
    inst.free()
    ex.cleanup()
    assert any(needle in m for m in logged), logged


def test_human_trajectory_on_buffers_equals_calling_the_trajectory():
    """buffered_trajectory evaluates a TaskTrajectory through its CasADi function on buffers
    (with the structurally zero entries scattered back): a HumanComponent following it sees the
    same numbers as TaskTrajectory(t)."""
    traj = default_scenario().trajectory
    for fn in (None, compiled.compiled(task_trajectory_function(), build=False)):
        comp = HumanComponent(1.0, 1.0, 1.0, buffered_trajectory(traj, fn))
        for k in range(150):  # through the ramp (1 s) and beyond
            comp.do_step(k * 0.01, 0.01)
            expected = traj(k * 0.01 + 0.01)  # the time do_step evaluates, t + h
            for port, value in zip(("x_d", "v_d", "a_d"), expected, strict=True):
                assert np.array_equal(comp.outputs[port], value), (k, port)
