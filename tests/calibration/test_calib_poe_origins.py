"""Calibrated POE model -> URDF joint origins: the URDF gives the POE poses at every q.

Truth: the POE product evaluated with ``scipy.linalg.expm`` of the twist matrices, against the
URDF chain evaluated as URDF defines it (origins times the joint motions, by Rodrigues' formula
here and by Pinocchio reading the written file).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from calibration.poe_origins import (
    ChainJoint,
    NoToolJointError,
    calibrated_origins,
    frame_on_twist,
    smallest_rotation,
)
from calibration.urdf_writer import set_joint_origins
from plant.robot import frame_to_vector, rpy_to_matrix

KINDS = ["fixed", "revolute", "continuous", "fixed", "prismatic", "revolute", "revolute",
         "fixed", "fixed"]


def joint_twist(kind: str, frame: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Space twist of a joint whose frame at q = 0 is ``frame`` (Lynch and Park 2017, 4.1)."""
    direction = frame[:3, :3] @ (axis / np.linalg.norm(axis))
    if kind == "prismatic":
        return np.concatenate([np.zeros(3), direction])
    return np.concatenate([direction, -np.cross(direction, frame[:3, 3])])


def nominal_twists(chain: list[ChainJoint]) -> tuple[np.ndarray, np.ndarray]:
    """Twists of the moving joints and the tip pose at q = 0 of a chain."""
    T, twists = np.eye(4), []
    for joint in chain:
        T = T @ joint.origin
        if joint.moves:
            twists.append(joint_twist(joint.kind, T, joint.axis))
    return np.array(twists), T


def _random_origin(rng) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(*rng.uniform(-np.pi, np.pi, 3))
    T[:3, 3] = rng.uniform(-0.4, 0.4, 3)
    return T


def random_chain(seed: int, kinds=tuple(KINDS)) -> list[ChainJoint]:
    rng = np.random.default_rng(seed)
    chain = []
    for i, kind in enumerate(kinds):
        axis = rng.normal(size=3) if i % 2 else np.eye(3)[i % 3] * (-1) ** i
        axis = axis / np.linalg.norm(axis)
        chain.append(ChainJoint(f"joint{i}", kind, _random_origin(rng), axis))
    return chain


def urdf_pose(chain: list[ChainJoint], origins: dict, q: np.ndarray) -> np.ndarray:
    """URDF's definition: each joint's origin, then its motion about / along its axis."""
    T, k = np.eye(4), 0
    for joint in chain:
        T = T @ origins.get(joint.name, joint.origin)
        if joint.moves:
            a = joint.axis / np.linalg.norm(joint.axis)
            motion = np.eye(4)
            if joint.kind == "prismatic":
                motion[:3, 3] = a * q[k]
            else:
                K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
                motion[:3, :3] = np.eye(3) + np.sin(q[k]) * K + (1 - np.cos(q[k])) * K @ K
            T, k = T @ motion, k + 1
    return T


def poe_pose(twists: np.ndarray, home: np.ndarray, q: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    for xi, qi in zip(twists, q, strict=True):
        X = np.zeros((4, 4))
        w = xi[:3]
        X[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        X[:3, 3] = xi[3:]
        T = T @ expm(X * qi)
    return T @ home


def perturbed(twists: np.ndarray, home: np.ndarray, kinds: list[str], seed: int, size=0.02):
    """Calibrated-like twists: directions turned, axis lines moved; home moved and turned."""
    rng = np.random.default_rng(seed)
    out = []
    for xi, kind in zip(twists, kinds, strict=True):
        R = rpy_to_matrix(*rng.normal(scale=size, size=3))
        if kind == "prismatic":
            out.append(np.concatenate([np.zeros(3), R @ xi[3:]]))
        else:
            w = R @ xi[:3]
            r = np.cross(xi[:3], xi[3:]) + rng.normal(scale=size, size=3)
            out.append(np.concatenate([w, -np.cross(w, r)]))
    H = np.eye(4)
    H[:3, :3] = rpy_to_matrix(*rng.normal(scale=size, size=3))
    H[:3, 3] = rng.normal(scale=size, size=3)
    return np.array(out), home @ H


def _moving_kinds(chain):
    return [j.kind for j in chain if j.moves]


@pytest.mark.parametrize("seed", range(3))
def test_nominal_twists_are_the_urdf_chain(seed):
    chain = random_chain(seed)
    twists, home = nominal_twists(chain)
    for q in np.random.default_rng(seed).uniform(-2, 2, (5, 5)):
        assert np.abs(urdf_pose(chain, {}, q) - poe_pose(twists, home, q)).max() < 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_calibrated_origins_give_the_calibrated_poses(seed):
    chain = random_chain(seed)
    twists0, home0 = nominal_twists(chain)
    twists, home = perturbed(twists0, home0, _moving_kinds(chain), seed + 10)
    origins = calibrated_origins(chain, twists, home)
    # the moving joints and the first fixed joint after the last one; nothing else
    assert sorted(origins) == ["joint1", "joint2", "joint4", "joint5", "joint6", "joint7"]
    for q in np.random.default_rng(seed).uniform(-2, 2, (8, 5)):
        assert np.abs(urdf_pose(chain, origins, q) - poe_pose(twists, home, q)).max() < 1e-12
    # and the origins moved only by about the size of the errors
    for name, T in origins.items():
        nominal = next(j for j in chain if j.name == name).origin
        assert np.abs(frame_to_vector(np.linalg.solve(nominal, T))).max() < 0.3


def test_frame_on_twist_is_the_nearest_frame_on_the_axis():
    rng = np.random.default_rng(4)
    F0 = _random_origin(rng)
    axis = np.array([0.0, 0.0, 1.0])
    xi0 = joint_twist("revolute", F0, axis)
    (xi,), _ = perturbed(xi0[None], np.eye(4), ["revolute"], 5)
    F = frame_on_twist("revolute", F0, axis, xi)
    assert np.abs(joint_twist("revolute", F, axis) - xi / np.linalg.norm(xi[:3])).max() < 1e-14
    # the origin is the foot of the perpendicular from the nominal one onto the new axis
    w = xi[:3] / np.linalg.norm(xi[:3])
    assert abs(float(w @ (F[:3, 3] - F0[:3, 3]))) < 1e-14
    # the rotation between them turns about the common normal (no turn about the axis)
    dR = F[:3, :3] @ F0[:3, :3].T
    w0 = F0[:3, :3] @ axis
    rotation_axis = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
    normal = np.cross(w0, w)
    assert np.linalg.norm(np.cross(rotation_axis, normal)) < 1e-12 * np.linalg.norm(normal)
    assert np.abs(dR @ w0 - w).max() < 1e-14


def test_smallest_rotation_half_turn():
    a = np.array([0.0, 0.6, 0.8])
    R = smallest_rotation(a, -a)
    assert np.abs(R @ a + a).max() < 1e-15 and abs(np.linalg.det(R) - 1) < 1e-15


def test_tip_on_the_last_moving_link():
    chain = random_chain(1, kinds=("revolute", "revolute", "revolute"))
    twists0, home0 = nominal_twists(chain)
    twists, home = perturbed(twists0, home0, _moving_kinds(chain), 3)
    with pytest.raises(NoToolJointError, match=r"arm\.urdf: the tip is the child link of moving "
                       r"joint 'joint2'.*choose as tip a link fixed"):
        calibrated_origins(chain, twists, home, source="arm.urdf")
    # a home pose turned about and slid along the calibrated last axis is representable
    F = frame_on_twist("revolute", home0, chain[-1].axis, twists[-1])
    slide = np.eye(4)
    slide[:3, 3] = 0.01 * chain[-1].axis
    turn = np.eye(4)
    turn[:3, :3] = expm(0.3 * _skew(chain[-1].axis))
    home = F @ turn @ slide
    origins = calibrated_origins(chain, twists, home)
    for q in np.random.default_rng(0).uniform(-2, 2, (5, 3)):
        assert np.abs(urdf_pose(chain, origins, q) - poe_pose(twists, home, q)).max() < 1e-12


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def chain_urdf(chain: list[ChainJoint]) -> str:
    """A URDF of the chain (links l0..lN, unit point masses so every parser accepts it)."""
    from calibration.urdf_writer import format_numbers
    from plant.robot import matrix_to_rpy

    lines = ['<?xml version="1.0"?>', '<robot name="chain">']
    for i in range(len(chain) + 1):
        lines += [f'  <link name="l{i}">', '    <inertial><mass value="1.0"/>',
                  '      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>',
                  "    </inertial>", "  </link>"]
    for i, j in enumerate(chain):
        lines += [
            f'  <joint name="{j.name}" type="{j.kind}">',
            f'    <origin xyz="{format_numbers(j.origin[:3, 3])}" '
            f'rpy="{format_numbers(np.array(matrix_to_rpy(j.origin[:3, :3])))}"/>',
            f'    <parent link="l{i}"/>', f'    <child link="l{i + 1}"/>',
            f'    <axis xyz="{format_numbers(j.axis)}"/>',
            '    <limit lower="-3" upper="3" effort="10" velocity="2"/>',
            "  </joint>",
        ]
    return "\n".join([*lines, "</robot>", ""])


@pytest.mark.parametrize("seed", range(2))
def test_pinocchio_reads_the_written_urdf_as_the_calibrated_model(seed):
    pin = pytest.importorskip("pinocchio")
    chain = random_chain(seed)
    twists0, home0 = nominal_twists(chain)
    twists, home = perturbed(twists0, home0, _moving_kinds(chain), seed + 20)
    text = set_joint_origins(chain_urdf(chain), calibrated_origins(chain, twists, home))
    model = pin.buildModelFromXML(text)
    data = model.createData()
    tip = model.getFrameId(f"l{len(chain)}")
    assert model.nv == 5  # (the continuous joint's q is its cosine and sine: nq = 6)
    for q in np.random.default_rng(seed).uniform(-2, 2, (10, 5)):
        pin.framesForwardKinematics(model, data, pin.integrate(model, pin.neutral(model), q))
        T = data.oMf[tip].homogeneous
        assert np.abs(T - poe_pose(twists, home, q)).max() < 1e-12
