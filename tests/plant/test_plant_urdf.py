"""The URDF reader: what it builds (closed forms) and every refusal (file and element named)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plant.catalog import load_robot
from plant.robot import rpy_to_matrix
from plant.urdf import MAX_JOINTS, UrdfError, read_urdf, tip_candidates

DATA = Path(__file__).parent / "data"

LINK = ('<link name="{name}"><inertial><origin xyz="{com}" rpy="{rpy}"/><mass value="{mass}"/>'
        '<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial></link>')


def link(name, mass=1.0, com="0 0 0", rpy="0 0 0", ixx=0.01, iyy=0.02, izz=0.03):
    return LINK.format(name=name, mass=mass, com=com, rpy=rpy, ixx=ixx, iyy=iyy, izz=izz)


def joint(name, parent, child, jtype="revolute", xyz="0 0 0", rpy="0 0 0", axis="0 0 1",
          extra='<limit lower="-1" upper="1" effort="1" velocity="1"/>'):
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
            f'{extra}</joint>')


def write(tmp_path: Path, *elements: str, name: str = "arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text('<?xml version="1.0"?>\n<robot name="arm">' + "".join(elements) + "</robot>")
    return path


def two_link(tmp_path: Path, *extra: str) -> Path:
    return write(tmp_path, '<link name="base"/>', link("l1"), link("l2"),
                 joint("j1", "base", "l1"), joint("j2", "l1", "l2", xyz="0.5 0 0"), *extra)


# --------------------------------------------------------------------------- what is read

def test_fixed_links_merge_with_the_parallel_axis_theorem(tmp_path):
    """Two point-like masses fixed together: total mass, COM and the inertia about it."""
    path = write(
        tmp_path, '<link name="base"/>', link("l1", mass=2.0, com="0 0 0", ixx=0, iyy=0, izz=0),
        link("lump", mass=1.0, com="0 0 0", ixx=0, iyy=0, izz=0),
        joint("j1", "base", "l1"),
        joint("fix", "l1", "lump", jtype="fixed", xyz="0.3 0 0", extra=""),
    )
    robot = read_urdf(path)
    assert robot.tip == "l1" and robot.n == 1
    assert robot.mass[0] == pytest.approx(3.0)
    np.testing.assert_allclose(robot.com[0], [0.1, 0, 0], atol=1e-15)
    # about the COM at x = 0.1: 2 kg at 0.1 m and 1 kg at 0.2 m -> Iyy = Izz = 0.06
    np.testing.assert_allclose(robot.inertia[0], np.diag([0.0, 0.06, 0.06]), atol=1e-15)


def test_inertial_frame_rotation_turns_the_tensor(tmp_path):
    path = write(tmp_path, '<link name="base"/>',
                 link("l1", rpy="0 0 1.5707963267948966", ixx=0.01, iyy=0.02, izz=0.03),
                 joint("j1", "base", "l1"))
    robot = read_urdf(path)
    R = rpy_to_matrix(0, 0, np.pi / 2)
    np.testing.assert_allclose(robot.inertia[0], R @ np.diag([0.01, 0.02, 0.03]) @ R.T,
                               atol=1e-16)
    np.testing.assert_allclose(np.diag(robot.inertia[0]), [0.02, 0.01, 0.03], atol=1e-16)


def test_joints_types_limits_axes_and_fixed_origins(tmp_path):
    robot = read_urdf(DATA / "slide_arm.urdf", tip="tool")
    assert robot.joint_names == ("j1", "j2", "j3", "j4")
    assert robot.joint_types == ("revolute", "prismatic", "revolute", "revolute")
    np.testing.assert_array_equal(robot.joint_min[[0, 1, 3]], [-3, -0.2, -2])
    assert robot.joint_min[2] == -np.inf and robot.joint_max[2] == np.inf  # continuous
    np.testing.assert_allclose(robot.axes[2], [2**-0.5, 2**-0.5, 0], atol=1e-16)
    assert robot.link_names == ("world", "link1", "link2", "link3", "link4")
    # the fixed world_to_base joint is composed into j1's origin: yaw 0.2 + 0.3, z 0.05 + 0.1
    np.testing.assert_allclose(robot.origins[0], [0.1, -0.2, 0.15, 0, 0, 0.5], atol=1e-15)
    # the tool frame is the fixed tool_joint
    np.testing.assert_allclose(robot.tool[:3, 3], [0, 0, 0.12], atol=1e-16)
    assert "gripper" in robot.description  # the locked finger is named
    assert robot.in_limits([0, 0, 100.0, 0]) and not robot.in_limits([0, 0.5, 0, 0])
    q = robot.random_configurations(50, np.random.default_rng(0))
    assert np.all(np.abs(q[:, 2]) <= np.pi)  # a continuous joint samples [-pi, pi]


def test_default_tip_is_the_only_leaf_and_branches_are_listed(tmp_path):
    assert read_urdf(two_link(tmp_path)).tip == "l2"
    branched = write(tmp_path, '<link name="base"/>', link("l1"), link("a"), link("b"),
                     joint("j1", "base", "l1"), joint("ja", "l1", "a"), joint("jb", "l1", "b"),
                     name="branched.urdf")
    assert tip_candidates(branched) == ["a", "b"]
    with pytest.raises(UrdfError, match=r"branched.urdf: .*choose the tip link.* a, b"):
        read_urdf(branched)
    robot = read_urdf(branched, tip="a")
    assert robot.joint_names == ("j1", "ja") and "jb" in robot.description


def test_load_robot_reads_a_urdf_and_its_tip(tmp_path):
    path = two_link(tmp_path)
    assert load_robot(path).tip == "l2"
    assert load_robot(str(path), tip="l1").n == 1
    with pytest.raises(ValueError, match="only for a URDF"):
        load_robot("planar2", tip="l1")


def test_massless_middle_body_is_fine(tmp_path):
    path = write(tmp_path, '<link name="base"/>', '<link name="l1"/>', link("l2"),
                 joint("j1", "base", "l1"), joint("j2", "l1", "l2", axis="1 0 0"))
    robot = read_urdf(path)
    assert robot.mass.tolist() == [0.0, 1.0]


# --------------------------------------------------------------------------- refusals

REFUSALS = {
    "not well-formed": (['<link name="base">'], "not well-formed XML"),
    "mimic on the chain": (
        [joint("j3", "l2", "l3", extra='<limit lower="-1" upper="1"/><mimic joint="j2"/>'),
         link("l3")], r"<joint name='j3'>: a mimic joint on the chain"),
    "floating": ([joint("j3", "l2", "l3", jtype="floating", extra=""), link("l3")],
                 r"<joint name='j3'>: type 'floating' is refused"),
    "planar": ([joint("j3", "l2", "l3", jtype="planar", extra=""), link("l3")],
               r"<joint name='j3'>: type 'planar' is refused"),
    "two parents": ([joint("j3", "base", "l2")], r"<joint name='j3'>: link 'l2' already has"),
    "unknown link": ([joint("j3", "l2", "nowhere")], r"<child link='nowhere'>: no such link"),
    "no limit": ([joint("j3", "l2", "l3", extra=""), link("l3")],
                 r"<joint name='j3'>: a revolute joint needs <limit"),
    "inverted limit": ([joint("j3", "l2", "l3", extra='<limit lower="1" upper="-1"/>'),
                        link("l3")], r"expected lower < upper"),
    "zero axis": ([joint("j3", "l2", "l3", axis="0 0 0"), link("l3")], "a zero axis"),
    "bad number": ([joint("j3", "l2", "l3", xyz="0 zero 0"), link("l3")],
                   r"<origin xyz='0 zero 0'>: expected 3 numbers"),
    "massless last link": ([joint("j3", "l2", "l3"), '<link name="l3"/>'],
                           r"<link name='l3'>: the last moving link .* no inertial"),
    "negative mass": ([joint("j3", "l2", "l3"), link("l3", mass=-1)], "expected a mass >= 0"),
    "not psd": ([joint("j3", "l2", "l3"), link("l3", ixx=-1)], "not positive semidefinite"),
    "duplicate link": ([link("l2")], r"<link name='l2'>: a second link of that name"),
    "doctype": (None, r"<!DOCTYPE robot>: document type declarations are refused"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_refusals_name_the_file_and_the_element(tmp_path, case):
    extra, message = REFUSALS[case]
    if case == "not well-formed":
        path = write(tmp_path, *extra)
    elif case == "doctype":
        path = tmp_path / "arm.urdf"
        path.write_text('<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a "aaaaaaaa">'
                        '<!ENTITY b "&a;&a;&a;&a;&a;&a;">]><robot name="x">&b;</robot>')
    else:
        path = two_link(tmp_path, *extra)
    with pytest.raises(UrdfError, match=message) as info:
        read_urdf(path)
    assert str(path) in str(info.value)


def test_refused_tips(tmp_path):
    path = two_link(tmp_path)
    with pytest.raises(UrdfError, match=r"unknown tip link 'hand'; links: base, l1, l2"):
        read_urdf(path, tip="hand")
    with pytest.raises(UrdfError, match=r"tip link 'base': no moving joint"):
        read_urdf(path, tip="base")


def test_more_than_max_joints_is_refused(tmp_path):
    n = MAX_JOINTS + 1
    parts = ['<link name="l0"/>'] + [link(f"l{i}") for i in range(1, n + 1)]
    parts += [joint(f"j{i}", f"l{i - 1}", f"l{i}") for i in range(1, n + 1)]
    with pytest.raises(UrdfError, match=f"{n} moving joints .* at most {MAX_JOINTS}"):
        read_urdf(write(tmp_path, *parts))
    parts = ['<link name="l0"/>'] + [link(f"l{i}") for i in range(1, MAX_JOINTS + 1)]
    parts += [joint(f"j{i}", f"l{i - 1}", f"l{i}") for i in range(1, MAX_JOINTS + 1)]
    assert read_urdf(write(tmp_path, *parts)).n == MAX_JOINTS


def test_a_missing_file_and_a_wrong_root_element(tmp_path):
    with pytest.raises(UrdfError, match="no such URDF file"):
        read_urdf(tmp_path / "none.urdf")
    path = tmp_path / "sdf.urdf"
    path.write_text("<sdf/>")
    with pytest.raises(UrdfError, match=r"root element <sdf>, expected <robot>"):
        read_urdf(path)


def test_command_line_exits_2_naming_the_file(tmp_path, capsys):
    from cosim.cli import main

    path = two_link(tmp_path, joint("j3", "l2", "l3", jtype="floating", extra=""), link("l3"))
    code = main(["simulate-measurements", "--robot", str(path), "--poses", "3",
                 "--out", str(tmp_path / "m.csv")])
    assert code == 2
    err = capsys.readouterr().err
    assert str(path) in err and "floating" in err and "Traceback" not in err


def test_a_urdf_robot_is_not_written_as_a_robot_file(tmp_path):
    from plant.catalog import save_robot

    robot = read_urdf(two_link(tmp_path))
    with pytest.raises(ValueError, match="keeps its URDF"):
        save_robot(robot, tmp_path / "arm.toml")
