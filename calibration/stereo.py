"""Binocular camera on the flange observing a planar dot board fixed in the world (Shi et al. 2021).

Geometry (OpenCV camera convention: z along the optical axis, x right, y down, pixels from the
top-left corner):

- ``T_flange_cam`` [4x4, m]: the left camera in the flange frame (hand–eye transform, assumed
  calibrated beforehand); the right camera sits ``baseline`` metres along the left camera's +x,
  with parallel optical axes (a rectified rig).
- The board is a ``rows x cols`` grid of dot centres, ``spacing`` metres apart, in the board's
  z = 0 plane, centred on the board origin; ``T_world_board`` places it in the world.

Measuring a pose: the true dot centres are projected into both images by ``cv2.projectPoints``,
Gaussian pixel noise (``pixel_sigma`` px, each coordinate) is added, the noisy pixel pairs are
triangulated by ``cv2.triangulatePoints``, the triangulated points are rigidly fitted to the board
model (Kabsch / SVD), and the flange pose follows as
``T_world_flange = T_world_board inv(T_cam_board) inv(T_flange_cam)``. Pixel noise therefore
becomes pose noise through real camera geometry, like on a real rig.

Examples
--------
The rigid fit (Kabsch) recovers a known transform from three points, without OpenCV:

>>> import numpy as np
>>> c, s = np.cos(0.3), np.sin(0.3)
>>> R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
>>> model = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
>>> T = rigid_fit(model, model @ R.T + [1.0, 2.0, 3.0])
>>> bool(np.allclose(T[:3, :3], R)), np.round(T[:3, 3], 9).tolist()
(True, [1.0, 2.0, 3.0])

With the flange at the world origin, the default hand–eye (camera 60 mm off the flange axis,
40 mm forward) places a board 0.74 m ahead of the flange 0.7 m ahead of the camera:

>>> camera = StereoCamera()
>>> board = np.eye(4)
>>> board[:3, 3] = [0.0, 0.0, 0.74]
>>> np.round(camera.cam_board(np.eye(4), board)[:3, 3], 9).tolist()
[0.0, 0.06, 0.7]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.extras import lazy_extra

cv2 = lazy_extra("calibration", "cv2")


class BoardNotVisibleError(ValueError):
    """The board is not fully inside both images (or is behind a camera) at this pose.

    A ``ValueError``: :func:`calibration.simulate.stereo_poses` skips such poses.
    """


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics: focal lengths, principal point, image size [px]; no distortion.

    Parameters
    ----------
    fx, fy : float, optional
        Focal lengths [px] (default 1400 each).
    cx, cy : float, optional
        Principal point [px] from the top-left corner (default 640, 512: the image centre).
    width, height : int, optional
        Image size [px] (default 1280 x 1024).
    """

    fx: float = 1400.0
    fy: float = 1400.0
    cx: float = 640.0
    cy: float = 512.0
    width: int = 1280
    height: int = 1024

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K.

        Returns
        -------
        numpy.ndarray
            ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` [px].
        """
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class DotBoard:
    """A planar grid of ``rows x cols`` dot centres ``spacing`` [m] apart, centred at 0.

    Parameters
    ----------
    rows : int, optional
        Dot rows, along the board's y axis (default 9).
    cols : int, optional
        Dot columns, along the board's x axis (default 11).
    spacing : float, optional
        Pitch [m] (default 0.03).
    """

    rows: int = 9
    cols: int = 11
    spacing: float = 0.03

    def points(self) -> np.ndarray:
        """Dot centres in the board frame, row by row.

        Returns
        -------
        numpy.ndarray
            Shape (rows * cols, 3) [m], z = 0, centred on the board origin.

        Examples
        --------
        >>> DotBoard(rows=2, cols=3, spacing=0.1).points()[:3].round(6).tolist()
        [[-0.1, -0.05, 0.0], [0.0, -0.05, 0.0], [0.1, -0.05, 0.0]]
        """
        i, j = np.meshgrid(np.arange(self.rows), np.arange(self.cols), indexing="ij")
        x = (j.ravel() - (self.cols - 1) / 2.0) * self.spacing
        y = (i.ravel() - (self.rows - 1) / 2.0) * self.spacing
        return np.stack([x, y, np.zeros_like(x)], axis=1)


def _default_hand_eye() -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [0.0, -0.06, 0.04]  # camera 60 mm off the flange axis, 40 mm forward
    return T


@dataclass(frozen=True)
class StereoCamera:
    """A rectified stereo pair on the flange; see the module docstring for the conventions.

    Parameters
    ----------
    intrinsics : Intrinsics, optional
        Of both cameras (default :class:`Intrinsics` ()).
    baseline : float, optional
        Right camera's offset along the left camera's +x [m] (default 0.1).
    pixel_sigma : float, optional
        Gaussian pixel noise per image coordinate [px] (default 0.1).
    board : DotBoard, optional
        The observed board (default :class:`DotBoard` ()).
    T_flange_cam : numpy.ndarray, optional
        The left camera in the flange frame, 4x4 [m] (default: 60 mm off the flange axis along
        -y, 40 mm forward along z, axes parallel to the flange's).
    """

    intrinsics: Intrinsics = field(default_factory=Intrinsics)
    baseline: float = 0.1
    pixel_sigma: float = 0.1
    board: DotBoard = field(default_factory=DotBoard)
    T_flange_cam: np.ndarray = field(default_factory=_default_hand_eye)

    def project(self, T_cam_board: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free pixel coordinates of the dots in the left and right images.

        Parameters
        ----------
        T_cam_board : numpy.ndarray
            Board pose in the left camera frame, 4x4 [m].

        Returns
        -------
        uv_left, uv_right : numpy.ndarray
            Pixel coordinates (u right, v down) [px], shape (rows * cols, 2) each.

        Raises
        ------
        BoardNotVisibleError
            When a dot is behind or within 50 mm of a camera, or outside an image.

        Examples
        --------
        A board facing the rig 0.5 m ahead: the disparity is ``fx * baseline / Z`` = 280 px,
        and triangulation with the rigid fit gives the pose back (needs OpenCV, the
        ``calibration`` extra):

        >>> camera = StereoCamera()
        >>> T = np.eye(4)
        >>> T[:3, :3] = np.diag([1.0, -1.0, -1.0])
        >>> T[:3, 3] = [0.05, 0.0, 0.5]
        >>> uv_left, uv_right = camera.project(T)
        >>> np.round(uv_left - uv_right, 6)[0].tolist()
        [280.0, 0.0]
        >>> bool(np.allclose(camera.estimate_cam_board(uv_left, uv_right), T))
        True
        """
        K = self.intrinsics.matrix()
        pts = self.board.points()
        out = []
        for shift in (0.0, -self.baseline):
            T = T_cam_board.copy()
            T[0, 3] += shift
            cam = pts @ T[:3, :3].T + T[:3, 3]
            if np.any(cam[:, 2] <= 0.05):
                raise BoardNotVisibleError("board behind or too close to a camera")
            rvec, _ = cv2.Rodrigues(T[:3, :3])
            uv, _ = cv2.projectPoints(pts, rvec, T[:3, 3], K, None)
            uv = uv.reshape(-1, 2)
            w, h = self.intrinsics.width, self.intrinsics.height
            if np.any(uv < 0) or np.any(uv[:, 0] > w - 1) or np.any(uv[:, 1] > h - 1):
                raise BoardNotVisibleError("board not fully inside the image")
            out.append(uv)
        return out[0], out[1]

    def estimate_cam_board(self, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
        """Board pose in the left camera frame from dot pixels: triangulation + rigid fit.

        Parameters
        ----------
        uv_left, uv_right : numpy.ndarray
            Dot pixels in the left and right images [px], shape (rows * cols, 2), in the
            order of :meth:`DotBoard.points`.

        Returns
        -------
        numpy.ndarray
            ``T_cam_board``, 4x4 [m] (``cv2.triangulatePoints``, then :func:`rigid_fit`).
        """
        K = self.intrinsics.matrix()
        P_left = K @ np.hstack([np.eye(3), np.zeros((3, 1))])
        P_right = K @ np.hstack([np.eye(3), np.array([[-self.baseline], [0.0], [0.0]])])
        X = cv2.triangulatePoints(
            P_left, P_right, uv_left.T.astype(float), uv_right.T.astype(float)
        )
        cam = (X[:3] / X[3]).T
        return rigid_fit(self.board.points(), cam)

    def visible(self, T_world_flange: np.ndarray, T_world_board: np.ndarray) -> bool:
        """True when every dot lies inside both images at this flange pose.

        Parameters
        ----------
        T_world_flange : numpy.ndarray
            Flange pose in the world, 4x4 [m].
        T_world_board : numpy.ndarray
            Board pose in the world, 4x4 [m].

        Returns
        -------
        bool
            Whether :meth:`project` succeeds.
        """
        try:
            self.project(self.cam_board(T_world_flange, T_world_board))
        except BoardNotVisibleError:
            return False
        return True

    def cam_board(self, T_world_flange: np.ndarray, T_world_board: np.ndarray) -> np.ndarray:
        """True board pose in the left camera frame.

        Parameters
        ----------
        T_world_flange : numpy.ndarray
            Flange pose in the world, 4x4 [m].
        T_world_board : numpy.ndarray
            Board pose in the world, 4x4 [m].

        Returns
        -------
        numpy.ndarray
            ``inv(T_world_flange T_flange_cam) T_world_board``, 4x4 [m].
        """
        T_world_cam = T_world_flange @ self.T_flange_cam
        return np.linalg.solve(T_world_cam, T_world_board)

    def measure_flange(
        self, T_world_flange: np.ndarray, T_world_board: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """A noisy measurement of the flange pose from one stereo image pair.

        Parameters
        ----------
        T_world_flange : numpy.ndarray
            True flange pose in the world, 4x4 [m].
        T_world_board : numpy.ndarray
            Board pose in the world (known), 4x4 [m].
        rng : numpy.random.Generator
            Source of the pixel noise.

        Returns
        -------
        numpy.ndarray
            ``T_world_board inv(T_cam_board) inv(T_flange_cam)`` from the noisy pixels, 4x4 [m].

        Raises
        ------
        BoardNotVisibleError
            When the board is not fully visible at this pose.
        """
        uv_l, uv_r = self.project(self.cam_board(T_world_flange, T_world_board))
        uv_l = uv_l + rng.normal(0.0, self.pixel_sigma, uv_l.shape)
        uv_r = uv_r + rng.normal(0.0, self.pixel_sigma, uv_r.shape)
        T_cam_board = self.estimate_cam_board(uv_l, uv_r)
        return T_world_board @ np.linalg.inv(T_cam_board) @ np.linalg.inv(self.T_flange_cam)


def rigid_fit(model: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Least-squares rigid transform with ``observed ~ R model + t`` (Kabsch, no scale).

    Parameters
    ----------
    model : numpy.ndarray
        Points in their own frame, shape (N, 3), N >= 3 not collinear.
    observed : numpy.ndarray
        The same points observed, shape (N, 3).

    Returns
    -------
    numpy.ndarray
        ``T`` = [R t; 0 1], 4x4, with ``det R = +1`` (no reflection).
    """
    mc, oc = model.mean(axis=0), observed.mean(axis=0)
    H = (model - mc).T @ (observed - oc)
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = oc - R @ mc
    return T
