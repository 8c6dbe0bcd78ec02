"""Calibrating a URDF robot: the POE model from its joint axes, the calibrated URDF, the CLI.

Truth: Pinocchio reading the URDF files (nominal, true and calibrated), and the known origin
errors of a simulated "true" UR5.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

from calibration.cli import main
from calibration.models import make_model, poe_model
from calibration.poe_origins import urdf_chain, write_calibrated_urdf
from calibration.urdf_writer import set_joint_origins
from plant.catalog import load_robot
from plant.kinematics import dh_to_poe, fk_function
from plant.robot import vector_to_frame

pin = pytest.importorskip("pinocchio")


def example_robot_urdf(relative: str) -> Path:
    """A URDF of the example-robot-data distribution (its files under cmeel.prefix/share)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (the dev extra)")
    path = Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relative}"))
    if not path.is_file():
        pytest.skip(f"example-robot-data has no {relative}")
    return path


@pytest.fixture(scope="module")
def ur5_urdf() -> Path:
    return example_robot_urdf("ur_description/urdf/ur5_robot.urdf")


#: A 3-joint arm with a prismatic joint between two revolute ones, tilted axes and fixed
#: joints before, between and after the moving ones.
SLIDER = """<?xml version="1.0"?>
<robot name="slider_arm">
  <link name="world"/>
  <link name="base"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0 0 0.3"/></joint>
  <link name="l1"><inertial><mass value="2"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2" rpy="0.1 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <link name="l1b"/>
  <joint name="spacer" type="fixed"><parent link="l1"/><child link="l1b"/>
    <origin xyz="0.05 0 0.1" rpy="0 0.2 0"/></joint>
  <link name="l2"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="l1b"/><child link="l2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.2" effort="10" velocity="1"/></joint>
  <link name="l3"><inertial><mass value="0.5"/><origin xyz="0.05 0 0"/>
    <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/></inertial></link>
  <joint name="wrist" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.1 0 0" rpy="0 -0.4 0"/><axis xyz="0 0 1"/></joint>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0.08 0.01 0" rpy="0 1.2 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def slider_urdf(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("slider") / "slider_arm.urdf"
    path.write_text(SLIDER)
    return path


def pinocchio_tip_poses(urdf: Path | str, tip: str, q: np.ndarray) -> np.ndarray:
    """Tip link poses of the URDF (Pinocchio) at joint positions q of the chain root -> tip
    (joints off the chain, e.g. fingers, at zero), (N, 4, 4)."""
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    frame = model.getFrameId(tip)
    chain = load_robot(urdf, tip=tip).joint_names
    columns = [model.joints[model.getJointId(name)].idx_v for name in chain]
    out = []
    for qi in np.atleast_2d(q):
        v = np.zeros(model.nv)
        v[columns] = qi
        pin.framesForwardKinematics(model, data, pin.integrate(model, pin.neutral(model), v))
        out.append(data.oMf[frame].homogeneous.copy())
    return np.array(out)


@pytest.mark.parametrize("case", ["ur5", "slider"])
def test_poe_model_of_a_urdf_is_pinocchios_kinematics(case, ur5_urdf, slider_urdf):
    urdf, tip = (ur5_urdf, "tool0") if case == "ur5" else (slider_urdf, "tool")
    robot = load_robot(urdf, tip=tip)
    model = poe_model(robot)
    q = robot.random_configurations(12, np.random.default_rng(1))
    T = model.predict(q, np.zeros(model.nx))
    assert np.abs(T - pinocchio_tip_poses(urdf, tip, q)).max() < 1e-12


def test_poe_model_counts_a_prismatic_joint_twice(slider_urdf):
    model = poe_model(load_robot(slider_urdf, tip="tool"))
    assert model.nx == 4 + 2 + 4 + 6
    assert model.names[4:6] == ["direction2.a", "direction2.b"]
    assert model.units[4:6] == ["rad", "rad"]
    with pytest.raises(ValueError, match="unknown error model"):
        make_model("hayati", load_robot(slider_urdf, tip="tool"))


# --------------------------------------------------------------------------- the true UR5

#: Origin errors of the "true" UR5 [m, rad]: every moving joint and the tool joint.
ERRORS = {
    "shoulder_pan_joint": [2e-4, -1e-4, 3e-4, 1e-3, -5e-4, 0.0],
    "shoulder_lift_joint": [-3e-4, 2e-4, 1e-4, 0.0, 8e-4, 1e-3],
    "elbow_joint": [5e-4, 0.0, -4e-4, -1e-3, 0.0, 5e-4],
    "wrist_1_joint": [0.0, 3e-4, 2e-4, 7e-4, 2e-3, 0.0],
    "wrist_2_joint": [-2e-4, -2e-4, 0.0, 0.0, -1e-3, 6e-4],
    "wrist_3_joint": [1e-4, 0.0, 3e-4, 5e-4, 0.0, -8e-4],
    "wrist_3_link-tool0_fixed_joint": [3e-4, -2e-4, 5e-4, 1e-3, -1e-3, 2e-3],
}


def perturbed_urdf(urdf: Path, tip: str, errors: dict, out: Path) -> Path:
    """The URDF with each named joint's origin composed with an error transform."""
    origins = {}
    for joint in urdf_chain(urdf, tip):
        if joint.name in errors:
            origins[joint.name] = joint.origin @ vector_to_frame(np.array(errors[joint.name]))
    out.write_text(set_joint_origins(urdf.read_text(), origins))
    return out


@pytest.fixture(scope="module")
def ur5_calibrated(ur5_urdf, tmp_path_factory):
    """simulate-measurements of the true UR5 (full poses, small noise), calibrate from the
    nominal URDF; the output folder and the files."""
    folder = tmp_path_factory.mktemp("ur5")
    true = perturbed_urdf(ur5_urdf, "tool0", ERRORS, folder / "ur5_true.urdf")
    csv = folder / "meas.csv"
    assert main(["simulate-measurements", "--robot", str(true), "--tip", "tool0", "--poses",
                 "60", "--sigma", "1e-5", "--seed", "4", "--out", str(csv)]) == 0
    out = folder / "cal"
    assert main(["calibrate", "--robot", str(ur5_urdf), "--tip", "tool0", "--measurements",
                 str(csv), "--holdout", "0.3", "--sigma-position", "1e-5", "--out",
                 str(out)]) == 0
    return folder, true, out


def test_calibrated_urdf_differs_only_in_the_chain_origins(ur5_urdf, ur5_calibrated):
    _, _, out = ur5_calibrated
    written = sorted(out.glob("*.urdf"))
    assert [p.name for p in written] == ["ur5_calibrated.urdf"]
    old = ur5_urdf.read_text().splitlines()
    new = written[0].read_text().splitlines()
    assert len(old) == len(new)
    changed = [(a, b) for a, b in zip(old, new, strict=True) if a != b]
    assert len(changed) == 7  # six moving joints and the tool joint, one <origin> line each
    report = (out / "report.md").read_text()
    assert "- URDF chain world -> tool0, joints 1 `shoulder_pan_joint`, 2" in report
    assert "joint origins (exact): pose RMS" in report
    chain = {j.name for j in urdf_chain(ur5_urdf, "tool0")}
    for a, b in changed:
        assert a.strip().startswith("<origin ") and b.strip().startswith("<origin ")
        index = old.index(a)
        joint = next(line for line in reversed(old[:index]) if "<joint " in line)
        assert joint.split('name="')[1].split('"')[0] in chain


def test_calibrated_urdf_is_the_true_robot_through_pinocchio(ur5_urdf, ur5_calibrated):
    """At random joint states the calibrated URDF (read by Pinocchio) puts the tool where the
    true URDF does, within the 10 um noise; the nominal URDF misses by millimetres."""
    _, true, out = ur5_calibrated
    robot = load_robot(true, tip="tool0")
    q = robot.random_configurations(50, np.random.default_rng(11))
    p_true = pinocchio_tip_poses(true, "tool0", q)[:, :3, 3]
    p_cal = pinocchio_tip_poses(out / "ur5_calibrated.urdf", "tool0", q)[:, :3, 3]
    p_nom = pinocchio_tip_poses(ur5_urdf, "tool0", q)[:, :3, 3]
    rms_cal = float(np.sqrt(np.mean(np.sum((p_cal - p_true) ** 2, axis=1))))
    rms_nom = float(np.sqrt(np.mean(np.sum((p_nom - p_true) ** 2, axis=1))))
    assert rms_nom > 1e-3 and rms_cal < 1e-5, (rms_nom, rms_cal)


@pytest.fixture(scope="module")
def ur5_fit(ur5_urdf, ur5_calibrated):
    """The POE calibration of the nominal UR5 on all simulated poses (in-process)."""
    from calibration.calibrate import calibrate
    from calibration.measurements import read_csv

    folder, _, _ = ur5_calibrated
    model = poe_model(load_robot(ur5_urdf, tip="tool0"))
    return model, calibrate(model, read_csv(folder / "meas.csv", n_joints=6),
                            sigma_position=1e-5)


def test_recovered_twists_are_the_true_urdfs(ur5_calibrated, ur5_fit):
    """The joint axes (directions and lines) of joints 1-5 and the tool point at q = 0 are what
    the true URDF says, within what 10 um of noise allows; the nominal ones are off by the
    injected errors. Tool-point positions cannot see the tool's rotation, nor two combinations
    of the last axis' tilt and offset (the identifiability report names them)."""
    _, true, _ = ur5_calibrated
    model, result = ur5_fit
    assert result.identifiability.dropped == [
        "axis6.a", "axis6.b", "home.rx", "home.ry", "home.rz"
    ]
    assert "axis6.a and omega6.b enter only as" in result.identifiability.null_combinations[0]
    true_twists, true_home = dh_to_poe(load_robot(true, tip="tool0"))
    twists, home = (np.asarray(v) for v in model.screws(result.x))
    twists = twists.reshape(-1, 6)
    nominal_twists, nominal_home = dh_to_poe(model.robot)
    off = np.abs(twists - true_twists)[:5].max()
    off_nominal = np.abs(nominal_twists - true_twists)[:5].max()
    assert off < 3e-5 and off_nominal > 1e-3, (off, off_nominal)
    assert np.abs(home[:3, 3] - true_home[:3, 3]).max() < 3e-5
    assert np.abs(nominal_home[:3, 3] - true_home[:3, 3]).max() > 1e-3


def test_calibrated_urdf_reproduces_the_calibrated_model(ur5_fit, tmp_path):
    """The reader and Pinocchio, reading the calibrated URDF, give the calibrated model's tool
    positions to 1e-9 m at random joint states."""
    model, result = ur5_fit
    twists, home = (np.asarray(v) for v in model.screws(result.x))
    cal = write_calibrated_urdf(model.robot, twists.reshape(-1, 6), home, tmp_path / "cal.urdf")
    q = model.robot.random_configurations(20, np.random.default_rng(3))
    p_model = model.predict(q, result.x)[:, :3, 3]
    p_pin = pinocchio_tip_poses(cal, "tool0", q)[:, :3, 3]
    reread = load_robot(cal, tip="tool0")
    p_reader = np.asarray(fk_function(reread).map(len(q))(q.T, reread.kinematic_parameters()))
    p_reader = p_reader.reshape(4, len(q), 4).transpose(1, 0, 2)[:, :3, 3]
    assert np.abs(p_pin - p_model).max() < 1e-9
    assert np.abs(p_reader - p_model).max() < 1e-9
    # the calibrated robot of the result is the same chain
    assert np.abs(result.robot.kinematic_parameters() - reread.kinematic_parameters()).max() \
        < 1e-12
    assert max(result.conversion_rms) < 1e-12


def test_prismatic_chain_calibrates_to_the_true_urdf(slider_urdf, tmp_path):
    """A revolute-prismatic-continuous arm with errors on every origin (the prismatic joint's
    direction included), measured noise-free: the calibrated URDF, through Pinocchio, is the
    true one to 1e-9 m, and is the calibrated model at every joint state."""
    from calibration.calibrate import calibrate
    from calibration.simulate import tracker_measurements

    errors = {"turn": [2e-3, -1e-3, 1e-3, 0.01, -0.02, 0.0],
              "slide": [1e-3, 2e-3, 0.0, 0.0, 0.015, -0.01],
              "wrist": [-2e-3, 0.0, 1e-3, 0.02, 0.0, 0.01],
              "tool_joint": [1e-3, 1e-3, -2e-3, 0.0, 0.01, 0.02]}
    true_file = perturbed_urdf(slider_urdf, "tool", errors, tmp_path / "true.urdf")
    true = load_robot(true_file, tip="tool")
    q = true.random_configurations(40, np.random.default_rng(5))
    meas = tracker_measurements(true, q, 0.0, np.random.default_rng(6))
    model = poe_model(load_robot(slider_urdf, tip="tool"))
    result = calibrate(model, meas, sigma_position=1e-5)
    twists, home = (np.asarray(v) for v in model.screws(result.x))
    cal = write_calibrated_urdf(model.robot, twists.reshape(-1, 6), home, tmp_path / "cal.urdf")
    q_test = true.random_configurations(20, np.random.default_rng(7))
    p_true = pinocchio_tip_poses(true_file, "tool", q_test)[:, :3, 3]
    p_cal = pinocchio_tip_poses(cal, "tool", q_test)[:, :3, 3]
    p_model = model.predict(q_test, result.x)[:, :3, 3]
    assert np.abs(p_cal - p_model).max() < 1e-9
    assert np.abs(p_cal - p_true).max() < 1e-9
    assert np.abs(pinocchio_tip_poses(slider_urdf, "tool", q_test)[:, :3, 3] - p_true).max() \
        > 1e-3


def test_panda_origins_carry_a_calibrated_model_exactly(tmp_path):
    """Panda (7 joints, three fixed joints after the wrist) to its TCP, with calibrated-like
    twists and tool pose (directions 20 mrad, lines and tool 20 mm off): the written URDF
    differs in the 7 moving joints' and ``panda_joint8``'s ``<origin>`` only, and Pinocchio
    and the reader give the POE poses (``scipy.linalg.expm``) to 1e-12."""
    from tests.calibration.test_calib_poe_origins import perturbed, poe_pose

    panda = example_robot_urdf("panda_description/urdf/panda.urdf")
    robot = load_robot(panda, tip="panda_hand_tcp")
    twists0, home0 = dh_to_poe(robot)
    twists, home = perturbed(twists0, home0, list(robot.joint_types), 9)
    cal = write_calibrated_urdf(robot, twists, home, tmp_path / "panda_calibrated.urdf")
    old, new = panda.read_text().splitlines(), cal.read_text().splitlines()
    changed = [i for i, (a, b) in enumerate(zip(old, new, strict=True)) if a != b]
    assert len(old) == len(new) and len(changed) == 8
    joints = [next(line for line in reversed(old[:i]) if "<joint " in line) for i in changed]
    assert [j.split('name="')[1].split('"')[0] for j in joints] == [
        *(f"panda_joint{k}" for k in range(1, 9))
    ]
    assert all(new[i].strip().startswith("<origin ") for i in changed)
    q = robot.random_configurations(10, np.random.default_rng(2))
    expected = np.array([poe_pose(twists, home, qi) for qi in q])
    assert np.abs(pinocchio_tip_poses(cal, "panda_hand_tcp", q) - expected).max() < 1e-12
    reread = load_robot(cal, tip="panda_hand_tcp")
    T = np.asarray(fk_function(reread).map(len(q))(q.T, reread.kinematic_parameters()))
    assert np.abs(T.reshape(4, len(q), 4).transpose(1, 0, 2) - expected).max() < 1e-12


def test_select_poses_takes_a_urdf(ur5_urdf, tmp_path):
    out = tmp_path / "poses.csv"
    assert main(["select-poses", "--robot", str(ur5_urdf), "--tip", "tool0", "--random", "40",
                 "--count", "20", "--out", str(out)]) == 0
    rows = [line for line in out.read_text().splitlines() if not line.startswith("#")]
    assert rows[0].startswith("q1,q2,q3,q4,q5,q6") and len(rows) == 21


# --------------------------------------------------------------------------- user errors

def test_cli_errors_name_the_file(ur5_urdf, tmp_path, capsys):
    panda = example_robot_urdf("panda_description/urdf/panda.urdf")
    csv = tmp_path / "m.csv"
    assert main(["simulate-measurements", "--robot", str(panda), "--out", str(csv)]) == 2
    err = capsys.readouterr().err
    assert str(panda) in err and "--tip" in err and "panda_leftfinger" in err
    assert main(["simulate-measurements", "--robot", str(ur5_urdf), "--tip", "flange9",
                 "--out", str(csv)]) == 2
    err = capsys.readouterr().err
    assert str(ur5_urdf) in err and "unknown tip link 'flange9'" in err
    assert "Traceback" not in err
    assert main(["simulate-measurements", "--robot", str(ur5_urdf), "--tip", "tool0",
                 "--poses", "30", "--out", str(csv)]) == 0
    base = ["calibrate", "--robot", str(ur5_urdf), "--measurements", str(csv),
            "--out", str(tmp_path / "o")]
    assert main([*base, "--tip", "tool0", "--model", "mdh"]) == 2
    assert "is a URDF robot" in capsys.readouterr().err
    assert main([*base, "--tip", "wrist_3_link"]) == 2
    err = capsys.readouterr().err
    assert str(ur5_urdf) in err and "'wrist_3_joint'" in err and "fixed joint" in err
    assert main(["calibrate", "--robot", "kr5_arc", "--tip", "tool0", "--measurements",
                 str(csv), "--out", str(tmp_path / "o")]) == 2
    assert "only for a URDF robot" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
