"""RobotPlant FMU, in-process and built (fmpy FMU2Slave).

Independent truths: the component the monolithic simulation uses
(plant.blocks.PlantComponent) and plant.kinematics.fk_function called directly; static
equilibrium under tau = G(q) - J^T f_ext (computed with plant.dynamics / plant.kinematics, so a
scrambled port order fails); bit-identical replays of saved states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.robot_plant_fmu import RobotPlant
from plant.blocks import PlantComponent
from plant.catalog import ROBOTS_DIR, load_robot
from plant.dynamics import dynamics_functions
from plant.kinematics import fk_function, jacobian_function
from tests.fmus.fmu_helpers import Extracted

H = 0.002
N = 6
Q0 = [0.1, -0.6, 0.4, 0.2, 0.5, -0.3]


def names(port: str, size: int) -> list[str]:
    return [f"{port}[{i + 1}]" for i in range(size)]


def torques(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = k * H
    tau = np.array([20 * math.sin(5 * t), 150.0, 60.0, 2.0, 1.0 * math.cos(3 * t), 0.2])
    f_ext = np.array([5.0, -3.0, 10.0 * t, 0.1, 0.0, -0.2])
    tau_d = np.array([0.5, 0.0, -0.5, 0.0, 0.05, 0.0])
    return tau, f_ext, tau_d


def pure_run(n_steps: int, substeps: int = 4, robot: str = "kr5_arc", q0=Q0) -> np.ndarray:
    """Rows [q, qd, x, v] from PlantComponent, stepped directly."""
    comp = PlantComponent(load_robot(robot), q0, substeps=substeps)
    rows = []
    for k in range(n_steps):
        tau, f_ext, tau_d = torques(k)
        comp.set_input("tau", tau)
        comp.set_input("f_ext", f_ext)
        comp.set_input("tau_d", tau_d)
        comp.do_step(k * H, H)
        rows.append(np.concatenate([comp.outputs[p] for p in ("q", "qd", "x", "v")]))
    return np.array(rows)


# ------------------------------------------------------------------ tier 1: in-process class
def make_class(robot: str = "kr5_arc") -> RobotPlant:
    s = RobotPlant(instance_name="p", resources=None)
    s.values["robot"][0] = robot
    s.values["q0"][:] = Q0
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def test_class_matches_pure_model_and_fk():
    s = make_class()
    rows = []
    for k in range(40):
        s.values["tau"][:], s.values["f_ext"][:], s.values["tau_d"][:] = torques(k)
        assert s.do_step(k * H, H)
        rows.append(np.concatenate([s.values[p] for p in ("q", "qd", "x", "v")]))
    assert np.array_equal(np.array(rows), pure_run(40))  # the same CasADi functions
    T = np.array(fk_function(N)(s.values["q"], load_robot("kr5_arc").kinematic_parameters()))
    np.testing.assert_allclose(s.values["R_ee"].reshape(3, 3), T[:3, :3], atol=1e-14)


@pytest.mark.parametrize(
    ("robot", "needle"),
    [
        ("no_such_robot", "robot = 'no_such_robot': unknown robot"),
        ("planar2", "robot = 'planar2' has 2 joints; this FMU has 6"),
    ],
)
def test_class_bad_robot_names_parameter(robot, needle):
    from fmus.shell import FmuParameterError

    s = RobotPlant(instance_name="p", resources=None)
    s.values["robot"][0] = robot
    s.enter_initialization_mode()
    with pytest.raises(FmuParameterError, match="robot"):
        s.exit_initialization_mode()
    assert any(needle in m.msg for m in s.log_queue), [m.msg for m in s.log_queue]


def test_class_negative_mass_file_names_parameter(tmp_path):
    from fmus.shell import FmuParameterError

    text = (ROBOTS_DIR / "kr5_arc.toml").read_text()
    assert "mass = [33.0, 35.0" in text
    bad = tmp_path / "bad_robot.toml"
    bad.write_text(text.replace("mass = [33.0, 35.0", "mass = [33.0, -35.0"))
    s = RobotPlant(instance_name="p", resources=None)
    s.values["robot"][0] = str(bad)
    s.enter_initialization_mode()
    with pytest.raises(FmuParameterError):
        s.exit_initialization_mode()
    msg = " ".join(m.msg for m in s.log_queue)
    assert f"robot = {str(bad)!r}" in msg and "mass" in msg and ">= 0" in msg


# ------------------------------------------------------------------ tier 2: the built FMU
@pytest.fixture(scope="module")
def plant_fmu(built_fmus) -> Extracted:
    ex = Extracted(built_fmus["RobotPlant"])
    yield ex
    ex.cleanup()


def start(ex: Extracted, name="p", robot="kr5_arc", q0=Q0, substeps=4):
    inst = ex.instance(name)
    params = {**dict(zip(names("q0", N), q0, strict=True)), "substeps": substeps, "robot": robot}
    inst.init(params)
    return inst


OUT = names("q", N) + names("qd", N) + names("x", 3) + names("v", 3)


def drive(inst, k0: int, k1: int) -> np.ndarray:
    rows = []
    for k in range(k0, k1):
        tau, f_ext, tau_d = torques(k)
        inst.set(
            {
                **dict(zip(names("tau", N), tau, strict=True)),
                **dict(zip(names("f_ext", 6), f_ext, strict=True)),
                **dict(zip(names("tau_d", N), tau_d, strict=True)),
            }
        )
        assert inst.step(k * H, H) == "ok", inst.messages
        rows.append(inst.get(OUT))
    return np.array(rows)


def test_fmu_matches_pure_model_step_by_step(plant_fmu):
    inst = start(plant_fmu)
    np.testing.assert_allclose(inst.get(names("q", N)), Q0, rtol=0, atol=0)
    got = drive(inst, 0, 50)
    inst.free()
    np.testing.assert_allclose(got, pure_run(50), rtol=1e-12, atol=1e-12)


def test_fmu_static_equilibrium_under_gravity_and_wrench(plant_fmu):
    rob = load_robot("kr5_arc")
    p = rob.dynamic_parameters()
    G = np.array(dynamics_functions(N).gravity_vector(Q0, p)).ravel()
    J = np.array(jacobian_function(N)(Q0, rob.kinematic_parameters()))
    wrench = np.array([30.0, -20.0, 50.0, 2.0, -1.0, 0.5])
    inst = start(plant_fmu)
    tau = G - J.T @ wrench
    inst.set(
        {
            **dict(zip(names("tau", N), tau, strict=True)),
            **dict(zip(names("f_ext", 6), wrench, strict=True)),
        }
    )
    for k in range(100):
        assert inst.step(k * H, H) == "ok"
    q, qd = inst.get(names("q", N)), inst.get(names("qd", N))
    inst.free()
    np.testing.assert_allclose(q, Q0, atol=1e-10)
    np.testing.assert_allclose(qd, 0.0, atol=1e-9)


def test_fmu_state_replay_and_serialization(plant_fmu):
    a = start(plant_fmu, "a")
    drive(a, 0, 10)
    state = a.slave.getFMUstate()
    blob = a.slave.serializeFMUstate(state)
    first = drive(a, 10, 25)
    a.slave.setFMUstate(state)
    a.slave.freeFMUstate(state)
    second = drive(a, 10, 25)
    b = start(plant_fmu, "b", robot="puma560", q0=[0.0] * N)  # everything comes from the state
    restored = b.slave.deSerializeFMUstate(blob)
    b.slave.setFMUstate(restored)
    b.slave.freeFMUstate(restored)
    third = drive(b, 10, 25)
    a.free()
    b.free()
    assert np.array_equal(first, second)
    assert np.array_equal(first, third)


def test_fmu_instances_independent_and_reset(plant_fmu):
    a = start(plant_fmu, "a")
    b = start(plant_fmu, "b", robot="puma560", q0=[0.2] * N, substeps=2)
    ra, rb = [], []
    for k in range(15):
        ra.append(drive(a, k, k + 1)[0])
        rb.append(drive(b, k, k + 1)[0])
    np.testing.assert_allclose(ra, pure_run(15), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rb, pure_run(15, 2, "puma560", [0.2] * N), rtol=1e-12, atol=1e-12)
    a.slave.reset()
    a.init({**dict(zip(names("q0", N), Q0, strict=True)), "substeps": 4, "robot": "kr5_arc"})
    again = drive(a, 0, 15)
    a.free()
    b.free()
    np.testing.assert_allclose(again, pure_run(15), rtol=1e-12, atol=1e-12)


def test_fmu_unknown_robot_is_logged_naming_it(plant_fmu):
    inst = plant_fmu.instance("bad")
    assert inst.init_status({"robot": "kr99_nonexistent"}) == "error"
    assert any(
        "robot = 'kr99_nonexistent'" in m for _, c, m in inst.messages if c == "logStatusError"
    ), inst.messages
    assert inst.step(0.0, H) == "error"
    inst.free()


def test_fmu_nan_torque_is_an_error_and_changes_nothing(plant_fmu):
    inst = start(plant_fmu)
    drive(inst, 0, 3)
    before = inst.get(OUT)
    inst.set({"tau[4]": math.inf})
    assert inst.step(3 * H, H) == "error"
    assert any("tau[4]" in m for _, _, m in inst.messages)
    assert inst.get(OUT) == before
    inst.free()
