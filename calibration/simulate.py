"""Simulated measurement systems: a laser tracker and the flange stereo camera (Shi et al. 2021).

The "true" robot's poses come from :func:`plant.kinematics.fk_function` at *model* joint angles;
the instruments add their noise, and the recorded joint angles are the controller's (the robot's
joint map inverted: identical unless the robot file has a ``[joint_map]``). Both produce
:class:`calibration.measurements.Measurements`, written to CSV like real data.

- Laser tracker: the tool point (flange centre for an identity tool) with isotropic Gaussian
  noise of ``sigma`` [m] per axis.
- Stereo camera: full flange pose from the images of a dot board (see :mod:`calibration.stereo`).
  Poses are planned so the board is seen: camera viewpoints on a cap around the board (distance,
  tilt and roll about the optical axis drawn at random), turned into joint angles by inverse
  kinematics on the *nominal* robot (LM on the pose residual of the plant's ``fk``), kept only if
  within the joint limits and the *true* robot sees the whole board in both images.

Examples
--------
A noise-free laser tracker on the planar two-link arm measures the closed-form FK; with two
targets on the tool, one row per target and pose, labelled:

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> robot = load_robot("planar2")
>>> rng = np.random.default_rng(0)
>>> meas = tracker_measurements(robot, np.array([[0.3, 0.5]]), 0.0, rng)
>>> np.round(meas.position, 6).tolist()
[[1.512702, 0.869405, 0.0]]
>>> targets = {"A": np.array([0.1, 0.0, 0.0]), "B": np.array([0.0, 0.1, 0.0])}
>>> meas = tracker_targets(robot, np.zeros((1, 2)), targets, 0.0, rng)
>>> np.round(meas.position, 6).tolist(), meas.labels["target"].tolist()
([[1.9, 0.0, 0.0], [1.8, 0.1, 0.0]], ['A', 'B'])
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from calibration.measurements import Measurements
from calibration.problem import LeastSquaresProblem
from calibration.solvers import solve_lm
from calibration.stereo import StereoCamera
from plant.kinematics import fk_function
from plant.robot import Robot


def true_poses(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Tool poses of ``robot`` at model joint angles ``q``, in one mapped call.

    Parameters
    ----------
    robot : plant.robot.Robot
        The (true) robot.
    q : numpy.ndarray
        Model joint angles [rad], shape (N, n) or (n,).

    Returns
    -------
    numpy.ndarray
        Tool poses in the world, shape (N, 4, 4) [m].
    """
    q = np.atleast_2d(q)
    T = np.asarray(fk_function(robot).map(q.shape[0])(q.T, robot.kinematic_parameters()))
    return T.reshape(4, q.shape[0], 4).transpose(1, 0, 2)


def tracker_measurements(
    robot: Robot, q: np.ndarray, sigma: float, rng: np.random.Generator
) -> Measurements:
    """Laser-tracker positions of the tool point with Gaussian noise.

    Parameters
    ----------
    robot : plant.robot.Robot
        The true robot.
    q : numpy.ndarray
        Model joint angles [rad], shape (N, n).
    sigma : float
        Noise per axis [m] (0: exact).
    rng : numpy.random.Generator
        Source of the noise.

    Returns
    -------
    calibration.measurements.Measurements
        Controller joint angles and the noisy positions [m]; no orientation.
    """
    T = true_poses(robot, q)
    p = T[:, :3, 3] + rng.normal(0.0, sigma, (T.shape[0], 3))
    return Measurements(
        robot.to_controller_angles(np.atleast_2d(q)), p, None,
        source=f"simulated laser tracker, sigma {sigma} m",
    )


def tracker_targets(
    robot: Robot,
    q: np.ndarray,
    targets: dict[str, np.ndarray],
    sigma: float,
    rng: np.random.Generator,
) -> Measurements:
    """Laser-tracker positions of every named target at every pose.

    Parameters
    ----------
    robot : plant.robot.Robot
        The true robot.
    q : numpy.ndarray
        Model joint angles [rad], shape (N, n).
    targets : dict of str to numpy.ndarray
        Target name to position in the tool frame, (3,) [m].
    sigma : float
        Noise per axis [m].
    rng : numpy.random.Generator
        Source of the noise.

    Returns
    -------
    calibration.measurements.Measurements
        ``N * len(targets)`` rows, pose by pose, one per target (``point`` set), labelled
        ``pose`` (0, 1, ...) and ``target`` (the name).
    """
    T = true_poses(robot, q)
    names = list(targets)
    pts = np.array([targets[k] for k in names])
    N, K = T.shape[0], len(names)
    TT = np.repeat(T, K, axis=0)
    tt = np.tile(pts, (N, 1))
    p = np.einsum("nij,nj->ni", TT[:, :3, :3], tt) + TT[:, :3, 3]
    p = p + rng.normal(0.0, sigma, p.shape)
    q_c = np.repeat(robot.to_controller_angles(np.atleast_2d(q)), K, axis=0)
    labels = {"pose": np.repeat(np.arange(N), K).astype(str), "target": np.tile(names, N)}
    return Measurements(
        q_c, p, None, source=f"simulated laser tracker ({K} targets), sigma {sigma} m",
        point=tt, labels=labels,
    )


def perturbed_robot(
    robot: Robot,
    rng: np.random.Generator,
    length_sigma: float = 5e-4,
    angle_sigma: float = 2e-3,
    name: str | None = None,
) -> Robot:
    """A "true" robot: Gaussian errors on theta_offset, d, a, alpha of every joint.

    Parameters
    ----------
    robot : plant.robot.Robot
        The nominal robot.
    rng : numpy.random.Generator
        Source of the errors.
    length_sigma : float, optional
        Standard deviation of the ``d`` and ``a`` errors [m] (default 5e-4).
    angle_sigma : float, optional
        Standard deviation of the ``theta_offset`` and ``alpha`` errors [rad] (default 2e-3).
    name : str or None, optional
        Name of the result (default ``None``: ``<name>_true``).

    Returns
    -------
    plant.robot.Robot
        The perturbed robot (everything else unchanged).
    """
    n = robot.n
    return replace(
        robot,
        name=name or f"{robot.name}_true",
        theta_offset=robot.theta_offset + rng.normal(0, angle_sigma, n),
        d=robot.d + rng.normal(0, length_sigma, n),
        a=robot.a + rng.normal(0, length_sigma, n),
        alpha=robot.alpha + rng.normal(0, angle_sigma, n),
    )


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera pose (OpenCV axes) at ``eye`` looking at ``target``."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, np.array([1.0, 0.0, 0.0]))
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return T


def _ik_problem(robot: Robot) -> LeastSquaresProblem:
    n = robot.n
    q = ca.SX.sym("q", n)
    target = ca.SX.sym("target", 12)
    T = fk_function(robot)(q, robot.kinematic_parameters())
    Rt = ca.reshape(target[3:], 3, 3)
    E = Rt.T @ T[0:3, 0:3]
    r = ca.vertcat(
        T[0:3, 3] - target[0:3],
        0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]),
    )
    return LeastSquaresProblem(q, target, r, np.zeros(12), [f"q{i + 1}" for i in range(n)])


def inverse_kinematics(
    problem: LeastSquaresProblem, T_target: np.ndarray, q_seed: np.ndarray
) -> tuple[np.ndarray, float]:
    """Joint angles reaching ``T_target`` from ``q_seed`` (LM, at most 60 iterations).

    Parameters
    ----------
    problem : calibration.problem.LeastSquaresProblem
        The pose residual of the nominal robot's ``fk`` in the joint angles (as
        :func:`stereo_poses` builds it); its ``data`` is set to the target.
    T_target : numpy.ndarray
        Wanted tool pose, 4x4 [m].
    q_seed : numpy.ndarray
        Start [rad], shape (n,).

    Returns
    -------
    q : numpy.ndarray
        Model joint angles [rad], shape (n,) (not checked against the joint limits).
    residual : float
        Norm of the final residual (position [m] and rotation [rad] combined); near 0 when
        the target was reached.
    """
    problem.data = np.concatenate([T_target[:3, 3], T_target[:3, :3].ravel(order="F")])
    sol = solve_lm(problem, q_seed, max_iterations=60)
    return sol.x, float(np.sqrt(2.0 * sol.cost))


def board_in_front(
    nominal: Robot, camera: StereoCamera, q_ref: np.ndarray, distance: float = 0.5
) -> np.ndarray:
    """A board pose facing the rig at ``q_ref``, ``distance`` [m] ahead, centred between cameras.

    Parameters
    ----------
    nominal : plant.robot.Robot
        The robot placing the rig.
    camera : calibration.stereo.StereoCamera
        The rig (its hand–eye transform and baseline).
    q_ref : numpy.ndarray
        Model joint angles [rad] of the reference pose.
    distance : float, optional
        Board distance along the left camera's optical axis [m] (default 0.5).

    Returns
    -------
    numpy.ndarray
        ``T_world_board``, 4x4 [m], its normal (z) pointing at the cameras.
    """
    T_wc = true_poses(nominal, q_ref)[0] @ camera.T_flange_cam
    T_cb = np.eye(4)
    T_cb[:3, :3] = np.diag([1.0, -1.0, -1.0])  # board normal toward the camera
    T_cb[:3, 3] = [camera.baseline / 2.0, 0.0, distance]
    return T_wc @ T_cb


def stereo_poses(
    nominal: Robot,
    true: Robot,
    camera: StereoCamera,
    T_world_board: np.ndarray,
    q_ref: np.ndarray,
    count: int,
    rng: np.random.Generator,
    distance: tuple[float, float] = (0.35, 0.7),
    max_tilt: float = 0.6,
    max_roll: float = 1.0,
    max_tries: int = 2000,
) -> np.ndarray:
    """``count`` joint vectors at which the board is fully visible (see the module docstring).

    Parameters
    ----------
    nominal : plant.robot.Robot
        The robot the poses are planned on (IK) and whose joint limits they keep.
    true : plant.robot.Robot
        The robot that must see the whole board at them.
    camera : calibration.stereo.StereoCamera
        The rig.
    T_world_board : numpy.ndarray
        Board pose in the world, 4x4 [m].
    q_ref : numpy.ndarray
        Seed of the IK [rad].
    count : int
        Poses wanted.
    rng : numpy.random.Generator
        Source of the viewpoints.
    distance : tuple of float, optional
        Range of the rig's distance from the board centre [m] (default 0.35 to 0.7).
    max_tilt : float, optional
        Largest angle between the sight line and the board normal [rad] (default 0.6).
    max_roll : float, optional
        Largest roll about the optical axis [rad] (default 1.0).
    max_tries : int, optional
        Viewpoints drawn at most (default 2000).

    Returns
    -------
    numpy.ndarray
        Model joint angles [rad], shape (count, n).

    Raises
    ------
    ValueError
        When fewer than ``count`` poses were found in ``max_tries`` viewpoints.
    """
    problem = _ik_problem(nominal)
    centre = T_world_board[:3, 3]
    normal = T_world_board[:3, 2]
    up = T_world_board[:3, 1]
    tangent = np.stack([T_world_board[:3, 0], T_world_board[:3, 1]])
    T_cf = np.linalg.inv(camera.T_flange_cam)
    offset = np.array([camera.baseline / 2.0, 0.0, 0.0])
    out = []
    for _ in range(max_tries):
        if len(out) == count:
            break
        tilt = rng.uniform(0, max_tilt)
        az = rng.uniform(-np.pi, np.pi)
        dist = rng.uniform(*distance)
        direction = np.cos(tilt) * normal + np.sin(tilt) * (
            np.cos(az) * tangent[0] + np.sin(az) * tangent[1]
        )
        eye = centre + dist * direction
        T_wc = _look_at(eye, centre, -up)
        roll = rng.uniform(-max_roll, max_roll)
        c, s = np.cos(roll), np.sin(roll)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        T_wc[:3, :3] = T_wc[:3, :3] @ Rz
        T_wc[:3, 3] = T_wc[:3, 3] - T_wc[:3, :3] @ offset  # rig midpoint on the sight line
        q, res = inverse_kinematics(problem, T_wc @ T_cf, q_ref)
        if res > 1e-6 or not nominal.in_limits(q):
            continue
        if camera.visible(true_poses(true, q)[0], T_world_board):
            out.append(q)
    if len(out) < count:
        raise ValueError(
            f"found only {len(out)} of {count} poses with the board in view after {max_tries} "
            "tries; draw more viewpoints (--max-tries), widen them (--max-tilt) or move the "
            "board (--board-distance, --q-ref)"
        )
    return np.array(out)


def stereo_measurements(
    true: Robot,
    camera: StereoCamera,
    T_world_board: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
) -> Measurements:
    """Full flange poses measured by the stereo camera at joint angles ``q``.

    Parameters
    ----------
    true : plant.robot.Robot
        The true robot.
    camera : calibration.stereo.StereoCamera
        The rig (its pixel noise).
    T_world_board : numpy.ndarray
        Board pose in the world (known), 4x4 [m].
    q : numpy.ndarray
        Model joint angles [rad], shape (N, n).
    rng : numpy.random.Generator
        Source of the pixel noise.

    Returns
    -------
    calibration.measurements.Measurements
        Controller joint angles, flange positions [m] and roll, pitch, yaw [rad].

    Raises
    ------
    calibration.stereo.BoardNotVisibleError
        When the board is not fully visible at a pose.
    """
    T = true_poses(true, q)
    T_meas = np.stack([camera.measure_flange(Ti, T_world_board, rng) for Ti in T])
    return Measurements.from_poses(
        true.to_controller_angles(q),
        T_meas,
        orientation=True,
        source=f"simulated stereo camera, pixel sigma {camera.pixel_sigma} px",
    )


def stereo_camera_board(
    true: Robot,
    camera: StereoCamera,
    T_world_board: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
) -> Measurements:
    """The stereo rig's own measurement at joint angles ``q``: the camera pose in the board
    frame, from noisy dot pixels (no hand–eye or board pose used; see
    :mod:`calibration.handeye`).

    Parameters
    ----------
    true : plant.robot.Robot
        The true robot.
    camera : calibration.stereo.StereoCamera
        The rig.
    T_world_board : numpy.ndarray
        Board pose in the world, 4x4 [m] (only to simulate the images).
    q : numpy.ndarray
        Model joint angles [rad], shape (N, n).
    rng : numpy.random.Generator
        Source of the pixel noise.

    Returns
    -------
    calibration.measurements.Measurements
        Controller joint angles and the left camera's pose in the board frame (position [m],
        roll, pitch, yaw [rad]).

    Raises
    ------
    calibration.stereo.BoardNotVisibleError
        When the board is not fully visible at a pose.
    """
    T = true_poses(true, q)
    out = []
    for Ti in T:
        uv_l, uv_r = camera.project(camera.cam_board(Ti, T_world_board))
        uv_l = uv_l + rng.normal(0.0, camera.pixel_sigma, uv_l.shape)
        uv_r = uv_r + rng.normal(0.0, camera.pixel_sigma, uv_r.shape)
        out.append(np.linalg.inv(camera.estimate_cam_board(uv_l, uv_r)))
    return Measurements.from_poses(
        true.to_controller_angles(q),
        np.stack(out),
        orientation=True,
        source=f"simulated stereo camera in the board frame, pixel sigma {camera.pixel_sigma} px",
    )
