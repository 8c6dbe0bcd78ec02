"""ImpedanceController and TrajectoryController FMUs against the components the monolithic
simulation uses (controllers.components.ImpedanceComponent, controllers.trajectory), in-process
and through fmpy, plus state replay across the IOIC's learning, iteration and blend phases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.controller_ports import IMPEDANCE, TRAJECTORY
from fmus.impedance_fmu import ImpedanceController
from fmus.ports import SCENARIO_Q0, SCENARIO_X0
from fmus.shell import FmuParameterError
from fmus.trajectory_fmu import TrajectoryController
from tests.fmus.fmu_helpers import Extracted

H = 0.01
# A short learning window so that learning, iteration, blend and convergence all happen in 80 steps
IOIC_FAST = {"interval": 0.05, "n_intervals": 10, "T_s": 0.2}


def names(port: str, size: int | None) -> list[str]:
    return [port] if size is None else [f"{port}[{i + 1}]" for i in range(size)]


def scalars(spec, values: dict) -> dict:
    out = {}
    for k, v in values.items():
        port = spec.port(k)
        vals = v if isinstance(v, list | tuple | np.ndarray) else [v]
        out.update(dict(zip(names(k, port.size), vals, strict=True)))
    return out


class OuterLoop:
    """The outer-loop plant the IOIC learns (Liu et al. 2025, eqs. 2-4) per axis, closed around it:
    e'' = u_e = a_d - a_r (a_d = 0), K_h f' + K_f f = K_c e; x_d = c fixed, x = c - e."""

    def __init__(self) -> None:
        self.e = np.array([0.01, -0.02, 0.015])
        self.ed = np.zeros(3)
        self.f = np.zeros(3)

    def inputs(self) -> dict:
        c = np.array(SCENARIO_X0)
        return {
            "x": c - self.e,
            "v": -self.ed,
            "f": self.f.copy(),
            "x_d": c,
            "v_d": np.zeros(3),
            "a_d": np.zeros(3),
        }

    def advance(self, a_r: np.ndarray) -> None:
        u = -np.asarray(a_r)
        for _ in range(10):  # explicit Euler substeps for f, exact double integrator for e
            dt = H / 10
            self.f = self.f + dt * (500.0 * self.e - self.f) / 0.2
            self.e = self.e + self.ed * dt + u * dt * dt / 2
            self.ed = self.ed + u * dt


IOIC_OUT = ("x_r", "v_r", "a_r", "M_d", "B_d", "K_d", "phase")
#: Steps before the policy iteration (0.05 s x 10 intervals).
LEARNING_STEPS = 50


def assert_ioic_equal(got: np.ndarray, ref: np.ndarray) -> None:
    assert np.array_equal(got[:LEARNING_STEPS], ref[:LEARNING_STEPS])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def ioic_reference(n_steps: int) -> np.ndarray:
    from controllers.components import ImpedanceComponent
    from controllers.ioic import IoicParameters

    comp = ImpedanceComponent(IoicParameters.default(3, **IOIC_FAST), np.array(SCENARIO_X0))
    loop = OuterLoop()
    rows = []
    for k in range(n_steps):
        for port, value in loop.inputs().items():
            comp.set_input(port, value)
        comp.do_step(k * H, H)
        loop.advance(comp.outputs["a_r"])
        rows.append(np.concatenate([comp.outputs[p] for p in IOIC_OUT]))
    return np.array(rows)


# ------------------------------------------------------------------ in-process
def test_ioic_class_matches_component_through_all_phases():
    s = ImpedanceController(instance_name="i", resources=None)
    for k, v in IOIC_FAST.items():
        s.values[k][0] = v
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    rows = []
    loop = OuterLoop()
    for k in range(80):
        for port, value in loop.inputs().items():
            s.values[port][:] = value
        assert s.do_step(k * H, H), s.log_queue[-1].msg
        loop.advance(s.values["a_r"])
        rows.append(np.concatenate([s.values[p] for p in IOIC_OUT]))
    ref = ioic_reference(80)
    assert_ioic_equal(np.array(rows), ref)
    assert ref[0, -1] == 0 and ref[-1, -1] == 3  # learning ... converged


def test_ioic_unstable_k0_names_parameter():
    s = ImpedanceController(instance_name="i", resources=None)
    s.values["K0"][:3] = [-40.0, 10.0, 0.2]
    s.enter_initialization_mode()
    with pytest.raises(FmuParameterError, match="K0"):
        s.exit_initialization_mode()
    assert any("K0" in m.msg and m.category == "logStatusError" for m in s.log_queue)


def test_trajectory_class_bad_switching_names_parameter():
    s = TrajectoryController(instance_name="t", resources=None)
    s.values["switching"][0] = "smooth"
    s.enter_initialization_mode()
    with pytest.raises(FmuParameterError, match="switching"):
        s.exit_initialization_mode()


# ------------------------------------------------------------------ through fmpy
@pytest.fixture(scope="module")
def ioic_fmu(built_fmus):
    ex = Extracted(built_fmus["ImpedanceController"])
    yield ex
    ex.cleanup()


@pytest.fixture(scope="module")
def ntsm_fmu(built_fmus):
    ex = Extracted(built_fmus["TrajectoryController"])
    yield ex
    ex.cleanup()


IOIC_NAMES = [n for p in IOIC_OUT for n in names(p, IMPEDANCE.port(p).size)]


def ioic_drive(inst, loop: OuterLoop, k0: int, k1: int) -> np.ndarray:
    rows = []
    for k in range(k0, k1):
        inst.set(scalars(IMPEDANCE, loop.inputs()))
        assert inst.step(k * H, H) == "ok", inst.messages[-3:]
        loop.advance(inst.get(names("a_r", 3)))
        rows.append(inst.get(IOIC_NAMES))
    return np.array(rows)


def test_ioic_fmu_matches_component_and_replays_state(ioic_fmu):
    import copy

    a = ioic_fmu.instance("a")
    a.init(scalars(IMPEDANCE, IOIC_FAST))
    loop = OuterLoop()
    head = ioic_drive(a, loop, 0, 20)  # in the learning phase
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    saved = copy.deepcopy(loop)
    tail = ioic_drive(a, loop, 20, 80)  # learning -> iteration -> blend -> converged
    assert_ioic_equal(np.vstack([head, tail]), ioic_reference(80))
    assert tail[-1, -1] == 3.0  # converged
    a.slave.setFMUstate(state)
    a.slave.freeFMUstate(state)
    assert_ioic_equal(ioic_drive(a, copy.deepcopy(saved), 20, 80), tail)
    b = ioic_fmu.instance("b")
    b.init()  # default (slow) learning settings: everything must come from the state
    restored = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(restored)
    b.slave.freeFMUstate(restored)
    assert_ioic_equal(ioic_drive(b, copy.deepcopy(saved), 20, 80), tail)
    a.free()
    b.free()


def test_ioic_fmu_unstable_k0_is_an_error_naming_it(ioic_fmu):
    inst = ioic_fmu.instance()
    assert inst.init_status({"K0[1]": -40.0}) == "error"
    assert any("K0" in m for _, c, m in inst.messages if c == "logStatusError"), inst.messages
    assert inst.step(0.0, H) == "error"
    inst.free()


def ntsm_inputs(k: int) -> dict:
    t = k * H
    q = np.array(SCENARIO_Q0) + 0.01 * np.sin(np.arange(1, 7) * t)
    return {
        "q": q,
        "qd": 0.01 * np.arange(1, 7) * np.cos(np.arange(1, 7) * t),
        "x_r": np.array(SCENARIO_X0) + np.array([0.0, 0.02 * math.sin(t), 0.01 * t]),
        "v_r": np.array([0.0, 0.02 * math.cos(t), 0.01]),
        "a_r": np.array([0.0, -0.02 * math.sin(t), 0.0]),
        "f_ext": np.array([1.0, -2.0, 0.5, 0.0, 0.0, 0.0]),
    }


NTSM_OUT = [n for p in ("tau", "q_r", "e") for n in names(p, 6)]


def ntsm_reference(n_steps: int) -> np.ndarray:
    from controllers.scenario import default_scenario
    from controllers.trajectory import TrajectoryController as Controller

    sc = default_scenario()
    comp = Controller(sc.controller_robot, sc.ntsm, sc.ik, q0=sc.q0)
    rows = []
    for k in range(n_steps):
        for port, value in ntsm_inputs(k).items():
            comp.set_input(port, value)
        comp.do_step(k * H, H)
        rows.append(np.concatenate([comp.outputs[p] for p in ("tau", "q_r", "e")]))
    return np.array(rows)


def ntsm_drive(inst, k0: int, k1: int) -> np.ndarray:
    rows = []
    for k in range(k0, k1):
        inst.set(scalars(TRAJECTORY, ntsm_inputs(k)))
        assert inst.step(k * H, H) == "ok", inst.messages[-3:]
        rows.append(inst.get(NTSM_OUT))
    return np.array(rows)


def test_trajectory_fmu_defaults_are_the_scenario_and_match_component(ntsm_fmu):
    a = ntsm_fmu.instance("a")
    a.init()
    head = ntsm_drive(a, 0, 10)
    state = a.slave.getFMUstate()
    tail = ntsm_drive(a, 10, 30)
    np.testing.assert_allclose(np.vstack([head, tail]), ntsm_reference(30), rtol=1e-12, atol=1e-12)
    a.slave.setFMUstate(state)
    a.slave.freeFMUstate(state)
    assert np.array_equal(ntsm_drive(a, 10, 30), tail)
    a.free()


def test_trajectory_fmu_unknown_robot_logged(ntsm_fmu):
    inst = ntsm_fmu.instance()
    assert inst.init_status({"robot": "nope"}) == "error"
    assert any("robot = 'nope'" in m for _, c, m in inst.messages if c == "logStatusError")
    assert inst.step(0.0, H) == "error"
    inst.free()


def test_port_defaults_are_the_controllers_defaults():
    """The port tables repeat the defaults as data; this catches drift from controllers/."""
    from controllers.ioic import IoicParameters
    from controllers.scenario import default_scenario

    d = IoicParameters.default(3)
    start = {p.name: p.start for p in IMPEDANCE.ports}
    for i, ax in enumerate(d.axes):  # per-axis ports
        assert (start["K_h"][i], start["K_f"][i], start["K_c"][i], start["R"][i]) == (
            ax.K_h, ax.K_f, ax.K_c, ax.R
        )
        assert np.array_equal(np.diag(start["Q"][3 * i : 3 * i + 3]), ax.Q)
        assert np.array_equal(start["K0"][3 * i : 3 * i + 3], ax.K0)
    for name in ("interval", "n_intervals", "T_s", "tol", "max_iter", "iterations_per_step",
                 "rank_rtol", "residual_tol", "cond_warn"):
        assert start[name] == getattr(d, name), name
    e = d.exploration
    assert (
        start["exploration_amplitude"],
        (start["band_min"], start["band_max"]),
        start["n_tones"],
        start["seed"],
    ) == ((e.amplitude,) * 3, tuple(e.band), e.n_tones, e.seed)
    sc = default_scenario()
    assert np.array_equal(start["x0"], sc.trajectory.center)
    t = {p.name: p.start for p in TRAJECTORY.ports}
    assert np.array_equal(t["q0"], sc.q0) and np.array_equal(t["ik_q_rest"], sc.ik.q_rest)
    for name in ("lambda1", "lambda2", "eta", "beta", "delta"):
        assert np.array_equal(t[name], getattr(sc.ntsm, name)), name
    assert (t["ratio"], t["mu"], t["switching"]) == (sc.ntsm.ratio, sc.ntsm.mu, sc.ntsm.switching)
    assert (t["ik_damping"], t["ik_gain"], t["ik_k_null"], t["ik_substeps"]) == (
        sc.ik.damping,
        sc.ik.gain,
        sc.ik.k_null,
        sc.ik.substeps,
    )
    assert (t["ik_k_limit"], t["ik_margin"]) == (sc.ik.k_limit, sc.ik.margin)
    assert np.isclose(sc.controller_robot.mass, sc.plant_robot.mass * t["mass_scale"]).all()
