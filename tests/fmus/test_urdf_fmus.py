"""FMUs built from a URDF: the UR5 of ``plant/robots/ur5.urdf`` (``robocosim build-fmus --robot``).

Truth: Pinocchio. The plant FMU, driven by ``robocosim run`` with joint torques from an input
file, follows ``scipy.integrate.solve_ivp`` on Pinocchio's ABA (``pinocchio.aba``, the same URDF)
within 1e-6 rad; the trajectory controller brings the tool of the UR5 plant to a reachable
target whose joint angles are known (Pinocchio's forward kinematics).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from cosim.cli import main

pin = pytest.importorskip("pinocchio", reason="Pinocchio (pin) is a test dependency")
pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[2]
UR5 = ROOT / "plant" / "robots" / "ur5.urdf"
STEP, SUBSTEPS, STOP = 0.01, 10, 1.0
HOLD = 0.05  # the torque file's rows [s]


def pinocchio_model():
    model = pin.buildModelFromUrdf(str(UR5))
    return model, model.createData()


def torques(times: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Gravity compensation at q0 plus a few N·m that change every row."""
    model, data = pinocchio_model()
    g = pin.rnea(model, data, q0, np.zeros(model.nv), np.zeros(model.nv))
    rng = np.random.default_rng(3)
    return g + rng.uniform(-4.0, 4.0, size=(times.size, model.nv)) * [1, 1, 1, 0.3, 0.3, 0.3]


def read_results(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    names = [h.split(" [")[0] for h in rows[0]]
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(names)}


@pytest.mark.parametrize("model", ["RobotPlantNative", "RobotPlant"])
def test_ur5_plant_fmu_follows_pinocchio_aba(ur5_fmus, tmp_path, model):
    from scipy.integrate import solve_ivp

    q0 = np.array([0.3, -1.2, 1.4, -0.6, 1.1, 0.2])
    rows = np.arange(0.0, STOP, HOLD)
    tau = torques(rows, q0)
    header = ["time [s]", *(f"plant.tau[{i + 1}] [N.m]" for i in range(6))]
    lines = [",".join(header)] + [
        ",".join(repr(float(v)) for v in (t, *row)) for t, row in zip(rows, tau, strict=True)
    ]
    (tmp_path / "tau.csv").write_text("\n".join(lines) + "\n")
    config = {
        "simulation": {"stop": STOP, "step": STEP},
        "instances": {"plant": {"fmu": str(ur5_fmus[model]),
                                "parameters": {"q0": q0.tolist(), "substeps": SUBSTEPS}}},
        "inputs": [{"file": "tau.csv"}],
        "outputs": {"variables": ["plant.q", "plant.qd"]},
    }
    path = tmp_path / "ur5.toml"
    path.write_text(tomli_w.dumps(config))
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    got = read_results(tmp_path / "out" / "results.csv")

    pmodel, pdata = pinocchio_model()

    def ode(_t, x, u):
        q, v = x[:6], x[6:]
        return np.concatenate([v, pin.aba(pmodel, pdata, q, v, u)])

    x, reference = np.concatenate([q0, np.zeros(6)]), [np.concatenate([q0, np.zeros(6)])]
    times = np.round(np.arange(1, round(STOP / STEP) + 1) * STEP, 12)
    t = 0.0
    for t_next in times:
        u = tau[int(np.floor(t / HOLD + 1e-9))]  # the row held over this step
        x = solve_ivp(ode, (t, t_next), x, args=(u,), method="DOP853", rtol=1e-12,
                      atol=1e-12).y[:, -1]
        reference.append(x)
        t = t_next
    reference = np.array(reference)
    np.testing.assert_allclose(got["time"], np.concatenate([[0.0], times]), atol=1e-12)
    q = np.stack([got[f"plant.q[{i + 1}]"] for i in range(6)], axis=1)
    error = np.abs(q - reference[:, :6]).max()
    assert error < 1e-6, f"max |q - q_pinocchio| = {error:.2e} rad"
    assert np.abs(q[-1] - q0).max() > 0.05  # it moved


def test_panda_seven_joints_tracks_a_reachable_target(tmp_path):
    """Panda (7 joints, one more than the 6 Cartesian coordinates): the IK controls the tool
    position, the 4-dimensional null space holds the rest posture; the tool reaches a target
    whose joint angles are known (Pinocchio's forward kinematics of the same URDF)."""
    import importlib.metadata

    from cosim.config.validate import load_and_validate
    from cosim.engine.master import run

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra)")
    urdf = Path(dist.locate_file(
        "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"))
    out = tmp_path / "fmus"
    assert main(["build-fmus", "--robot", str(urdf), "--tip", "panda_hand", "--out", str(out),
                 "--native"]) == 0
    q_start = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])
    q_goal = q_start + [0.3, 0.2, -0.2, 0.3, 0.1, -0.2, 0.0]
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    q_full = np.zeros(model.nq)
    q_full[:7] = q_goal  # the fingers (off the chain) at zero
    pin.framesForwardKinematics(model, data, q_full)
    target = data.oMf[model.getFrameId("panda_hand")].translation.copy()
    config = {
        "connections": ["plant.q -> ntsm.q", "plant.qd -> ntsm.qd", "ntsm.tau -> plant.tau"],
        "simulation": {"stop": 4.0, "step": 0.01},
        "instances": {
            "plant": {"fmu": str(out / "RobotPlantNative.fmu"),
                      "parameters": {"q0": q_start.tolist()}},
            "ntsm": {"fmu": str(out / "TrajectoryControllerNative.fmu"),
                     "parameters": {"q0": q_start.tolist(), "ik_q_rest": q_start.tolist(),
                                    "x_r": target.tolist(), "mass_scale": 1.0}},
        },
        "outputs": {"variables": ["plant.x", "plant.q", "ntsm.q_r"]},
    }
    path = tmp_path / "panda.toml"
    path.write_text(tomli_w.dumps(config))
    result = run(load_and_validate(path))
    assert result.ok, result.error
    def final(name: str, size: int, row: int = -1) -> np.ndarray:
        return np.array([result.data[row, result.names.index(f"{name}[{i + 1}]")]
                         for i in range(size)])

    q_full[:7] = final("ntsm.q_r", 7)  # where the IK put the joint reference
    pin.framesForwardKinematics(model, data, q_full)
    reference = data.oMf[model.getFrameId("panda_hand")].translation
    assert np.linalg.norm(target - reference) < 1e-4  # the DLS bias: micrometres
    assert np.linalg.norm(target - final("plant.x", 3)) < 1e-3
    assert np.linalg.norm(target - final("plant.x", 3, 0)) > 0.05  # it moved
