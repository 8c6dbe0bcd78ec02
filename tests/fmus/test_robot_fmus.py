"""FMUs built for one robot (``robocosim build-fmus --robot FILE``).

Truth: the plant FMUs of a calibrated KR5 (a robot file of :func:`plant.catalog.save_robot` with
changed DH values) step as the Python model on that robot's parameters, and report the tool
position of the Denavit-Hartenberg product written out here in numpy (not the project's
kinematics), which is millimetres away from the nominal robot's; a 2-joint arm's plant and
trajectory controller, sized to 2 joints, bring the tool to a reachable target whose joint
angles are known.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import fmpy
import numpy as np
import pytest
import tomli_w

from cosim.cli import main
from plant.catalog import load_robot

pytestmark = pytest.mark.fmu

Q0 = np.array([0.1, -1.0, 1.2, 0.3, 0.9, -0.2])
TAU = np.array([5.0, 40.0, 15.0, 1.0, 2.0, 0.5])


def dh_tool_position(robot, q: np.ndarray) -> np.ndarray:
    """Tool position [m]: base · Π Rz(q + θ) Tz(d) Tx(a) Rx(α) Ry(β) · tool, in numpy."""

    def rot(axis: int, angle: float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        R = np.eye(4)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R

    def trans(axis: int, length: float) -> np.ndarray:
        T = np.eye(4)
        T[axis, 3] = length
        return T

    T = robot.base.copy()
    for i in range(robot.n):
        T = T @ rot(2, q[i] + robot.theta_offset[i]) @ trans(2, robot.d[i])
        T = T @ trans(0, robot.a[i]) @ rot(0, robot.alpha[i]) @ rot(1, robot.beta[i])
    return (T @ robot.tool)[:3, 3]


def simulate(fmu: Path, steps: int, start: dict) -> np.ndarray:
    return fmpy.simulate_fmu(
        str(fmu), stop_time=steps * 0.01, step_size=0.01, output_interval=0.01,
        start_values=start,
    )


@pytest.mark.parametrize("model", ["RobotPlantNative", "RobotPlant"])
def test_calibrated_plant_fmu_steps_the_calibrated_robot(calibrated_kr5, calibrated_kr5_fmus,
                                                          model):
    from plant.plant_model import input_size, plant_step_function

    robot = load_robot(calibrated_kr5)
    start = {f"q0[{i + 1}]": v for i, v in enumerate(Q0)}
    start |= {f"tau[{i + 1}]": v for i, v in enumerate(TAU)}
    got = simulate(calibrated_kr5_fmus[model], 20, start)
    assert got["time"][0] == 0.0 and len(got) == 21
    # the Python model on the calibrated parameters, 4 RK4 substeps per 10 ms
    step, p = plant_step_function(6, 4), robot.dynamic_parameters()
    u = np.zeros(input_size(6))
    u[:6] = TAU
    x = np.concatenate([Q0, np.zeros(6)])
    for k, row in enumerate(got):
        q = np.array([row[f"q[{i + 1}]"] for i in range(6)])
        qd = np.array([row[f"qd[{i + 1}]"] for i in range(6)])
        np.testing.assert_allclose(np.concatenate([q, qd]), x, rtol=0, atol=1e-12, err_msg=k)
        tool = np.array([row[f"x[{i + 1}]"] for i in range(3)])
        np.testing.assert_allclose(tool, dh_tool_position(robot, q), rtol=0, atol=1e-12)
        x = np.asarray(step(x, u, p, 0.01)).ravel()
    nominal = dh_tool_position(load_robot("kr5_arc"), Q0)
    assert np.linalg.norm(dh_tool_position(robot, Q0) - nominal) > 1e-3  # not the nominal robot


def test_calibrated_fmus_are_sized_and_named(calibrated_kr5_fmus):
    assert sorted(calibrated_kr5_fmus) == [
        "RobotPlant", "RobotPlantNative", "TrajectoryController", "TrajectoryControllerNative"]
    for fmu in calibrated_kr5_fmus.values():
        md = fmpy.read_model_description(str(fmu))
        robot = next(v for v in md.modelVariables if v.name == "robot")
        assert robot.start == "kr5_arc_calibrated"


def test_native_fmu_refuses_another_robot(calibrated_kr5_fmus, calibrated_kr5):
    messages = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        fmpy.simulate_fmu(
            str(calibrated_kr5_fmus["RobotPlantNative"]), stop_time=0.01,
            start_values={"robot": str(calibrated_kr5)},
            logger=lambda *args: messages.append(args[-1].decode()), debug_logging=True,
        )
    assert any("kr5_arc_calibrated" in m and "build-fmus --robot" in m for m in messages)


def test_build_fmus_bad_input_exits_2(tmp_path, capsys):
    missing = tmp_path / "missing.toml"
    assert main(["build-fmus", "--robot", str(missing), "--out", str(tmp_path)]) == 2
    assert str(missing) in capsys.readouterr().err
    assert main(["build-fmus", "--tip", "tool0", "--out", str(tmp_path)]) == 2
    assert "--tip needs --robot" in capsys.readouterr().err
    kinematic = tmp_path / "kinematic.toml"
    data = tomllib.loads((Path(load_robot.__code__.co_filename).parent / "robots" /
                          "planar2.toml").read_text())
    data.pop("dynamics")
    kinematic.write_text(tomli_w.dumps(data))
    assert main(["build-fmus", "--robot", str(kinematic), "--out", str(tmp_path)]) == 2
    assert "no [dynamics]" in capsys.readouterr().err
    robot = str(Path(load_robot.__code__.co_filename).parent / "robots" / "planar2.toml")
    assert main(["build-fmus", "--robot", robot, "--out", str(tmp_path), "Human"]) == 2
    assert "unknown FMU 'Human'" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.fmu"))


def test_two_joint_arm_tracks_a_reachable_target(tmp_path):
    """planar2 (2 joints, fewer than the 3 position coordinates): the IK controls the position;
    a target in the arm's plane is reached."""
    from cosim.config.validate import load_and_validate
    from cosim.engine.master import run

    robots = Path(load_robot.__code__.co_filename).parent / "robots"
    out = tmp_path / "fmus"
    assert main(["build-fmus", "--robot", str(robots / "planar2.toml"), "--out", str(out),
                 "--python"]) == 0
    robot = load_robot("planar2")
    q_start, q_goal = np.array([0.3, 0.8]), np.array([0.7, 0.4])
    target = dh_tool_position(robot, q_goal)
    config = {
        "connections": ["plant.q -> ntsm.q", "plant.qd -> ntsm.qd", "ntsm.tau -> plant.tau"],
        "simulation": {"stop": 4.0, "step": 0.01},
        "instances": {
            "plant": {"fmu": str(out / "RobotPlant.fmu"),
                      "parameters": {"q0": q_start.tolist()}},
            "ntsm": {"fmu": str(out / "TrajectoryController.fmu"),
                     "parameters": {"q0": q_start.tolist(), "ik_q_rest": q_goal.tolist(),
                                    "x_r": target.tolist()}},
        },
        "outputs": {"variables": ["plant.x", "plant.q"]},
    }
    path = tmp_path / "planar2.toml"
    path.write_text(tomli_w.dumps(config))
    result = run(load_and_validate(path))
    assert result.ok, result.error
    x = np.array([result.data[-1, result.names.index(f"plant.x[{i}]")] for i in (1, 2, 3)])
    assert np.linalg.norm(x - target) < 1e-3
