"""Hand–eye transform and calibration-board pose identified together with the joint geometry.

A flange camera (the stereo rig of Shi et al. (2021)) measures the board in its own frame.
Converting that to a flange pose in the world needs the hand–eye transform ``X`` (camera in the
flange frame) and the board pose ``W`` (board in the world) — both are only roughly known on a
real cell. Here the camera pose in the board frame, the inverse of what the rig measures, is the
measurement, and ``W`` and ``X`` are unknowns of the error model::

    T_board_cam(q, x) = W(x_W)^-1  fk(q, p_kin + S x_kin)  X(x_X)

with ``W = frame(w0 + x_W)``, ``X = frame(h0 + x_X)`` (``[x, y, z, roll, pitch, yaw]`` increments
of the starting guesses ``w0``, ``h0``; names ``board.*``, ``handeye.*``) and the standard DH
joint errors. The world frame is the robot's base frame (``base`` of the robot file, fixed).

Gauge: ``W`` absorbs ``theta_offset1`` and ``d1`` (a rotation about and a shift along joint 1's
axis, which commute with the joint), ``X`` absorbs joint ``n``'s ``theta_offset, d, a, alpha``;
the identifiability ranking (frames expected metres/radians off, joints millimetres) keeps the
frames and drops those six joint parameters, which stay nominal. The identified ``W`` and ``X``
are therefore the board and camera *relative to the nominal joint-1 and joint-n geometry*.

Registration of ``W`` and ``X`` works as for base/tool frames
(:mod:`calibration.registration`): the left frame is ``W^-1 B``, the right ``tool X``.

Examples
--------
The planar two-link arm (flange at (1.8, 0, 0) m at ``q = 0``) seen from a board 1 m along
the world x axis: the camera sits 0.8 m along the board's x axis; a hand–eye error of 50 mm
along the flange z axis moves it by that much.

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> W = np.eye(4)
>>> W[:3, 3] = [1.0, 0.0, 0.0]
>>> model = camera_board_model(load_robot("planar2"), board=W)
>>> model.kind, model.nx
('dh+handeye', 20)
>>> np.round(model.predict(np.zeros(2), np.zeros(model.nx))[0, :3, 3], 6).tolist()
[0.8, 0.0, 0.0]
>>> x = np.zeros(model.nx)
>>> x[model.names.index("handeye.z")] = 0.05
>>> np.round(model.predict(np.zeros(2), x)[0, :3, 3], 6).tolist()
[0.8, 0.0, 0.05]
>>> board, hand_eye = frames_of(model, np.zeros(model.nx))
>>> bool(np.allclose(board, W)), bool(np.allclose(hand_eye, np.eye(4)))
(True, True)
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from calibration.models import _DH_JOINT_FREE, ErrorModel, model_angles
from plant.kinematics import fk_function, frame_transform
from plant.robot import Robot, frame_to_vector, kinematic_parameter_names

_FRAME = ("x", "y", "z", "roll", "pitch", "yaw")


def _inverse(T: ca.SX) -> ca.SX:
    R = T[0:3, 0:3]
    p = T[0:3, 3]
    return ca.vertcat(ca.horzcat(R.T, -R.T @ p), ca.horzcat(0, 0, 0, 1))


def camera_board_model(
    robot: Robot, board: np.ndarray | None = None, hand_eye: np.ndarray | None = None
) -> ErrorModel:
    """Error model of the camera pose in the board frame (module docstring).

    Parameters
    ----------
    robot : plant.robot.Robot
        The nominal robot; its ``base`` is the (fixed) world frame.
    board : numpy.ndarray or None, optional
        Starting guess ``w0`` of the board pose in the world, 4x4 [m] (default ``None``:
        identity; registration finds it).
    hand_eye : numpy.ndarray or None, optional
        Starting guess ``h0`` of the camera in the flange frame, 4x4 [m] (default ``None``:
        identity).

    Returns
    -------
    calibration.models.ErrorModel
        Kind ``"dh+handeye"``: ``theta_offset, d, a, alpha`` per joint, then ``board.*`` and
        ``handeye.*`` (``x, y, z`` [m], ``roll, pitch, yaw`` [rad] increments of the
        guesses); ``frames`` holds the prefixes and ``w0``, ``h0``.
    """
    n = robot.n
    w0 = frame_to_vector(np.eye(4) if board is None else board)
    h0 = frame_to_vector(np.eye(4) if hand_eye is None else hand_eye)
    all_names = kinematic_parameter_names(n)
    joint = [f"{p}{i + 1}" for i in range(n) for p in _DH_JOINT_FREE]
    names = joint + [f"board.{p}" for p in _FRAME] + [f"handeye.{p}" for p in _FRAME]
    S = np.zeros((len(all_names), len(names)))
    for k, name in enumerate(joint):
        S[all_names.index(name), k] = 1.0
    units = [
        "rad" if any(a in nm for a in ("theta", "alpha", "roll", "pitch", "yaw")) else "m"
        for nm in names
    ]
    q = ca.SX.sym("q", n)
    x = ca.SX.sym("x", len(names))
    nj = len(joint)
    p = ca.DM(robot.kinematic_parameters()) + ca.DM(S) @ x
    W = frame_transform(ca.DM(w0) + x[nj : nj + 6])
    X = frame_transform(ca.DM(h0) + x[nj + 6 : nj + 12])
    T = _inverse(W) @ fk_function(n)(model_angles(robot, q), p) @ X
    pose = ca.Function("pose", [q, x], [T], ["q", "x"], ["T"])
    model = ErrorModel("dh+handeye", robot, names, units, pose, S)
    model.frames = {"left": "board", "right": "handeye", "w0": w0, "h0": h0}
    return model


def frames_of(model: ErrorModel, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The board pose and the hand–eye transform of a :func:`camera_board_model` at errors ``x``.

    Parameters
    ----------
    model : calibration.models.ErrorModel
        A model of :func:`camera_board_model`.
    x : numpy.ndarray
        Its error vector, shape (nx,).

    Returns
    -------
    W : numpy.ndarray
        Board pose in the world, 4x4 [m].
    X : numpy.ndarray
        Camera pose in the flange frame, 4x4 [m].
    """
    from plant.robot import vector_to_frame

    nj = model.nx - 12
    W = vector_to_frame(model.frames["w0"] + x[nj : nj + 6])
    X = vector_to_frame(model.frames["h0"] + x[nj + 6 : nj + 12])
    return W, X
