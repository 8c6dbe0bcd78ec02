"""Stereo camera: exact without noise, unbiased with noise, spread growing with pixel noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibration.stereo import BoardNotVisibleError, StereoCamera, rigid_fit


def _scene(camera: StereoCamera, distance: float = 0.6):
    """Board on a table, flange above it pointing down, rig midpoint over the board centre."""
    T_board = np.eye(4)
    T_board[:3, 3] = [1.2, 0.1, 0.4]
    T_cam = np.eye(4)
    T_cam[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_cam[:3, 3] = T_board[:3, 3] + [-camera.baseline / 2, 0.0, distance]
    return T_cam @ np.linalg.inv(camera.T_flange_cam), T_board


def _pose_error(T_est: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    E = T_true[:3, :3].T @ T_est[:3, :3]
    rot = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    return np.concatenate([T_est[:3, 3] - T_true[:3, 3], rot])


def test_rigid_fit_recovers_a_known_transform():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(20, 3))
    T = np.eye(4)
    T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0] * np.sign(np.linalg.det(np.eye(3)))
    if np.linalg.det(T[:3, :3]) < 0:
        T[:3, 0] *= -1
    T[:3, 3] = [0.3, -0.2, 1.0]
    np.testing.assert_allclose(rigid_fit(pts, pts @ T[:3, :3].T + T[:3, 3]), T, atol=1e-12)


def test_noise_free_measurement_is_exact():
    camera = StereoCamera(pixel_sigma=0.0)
    T_flange, T_board = _scene(camera)
    T = camera.measure_flange(T_flange, T_board, np.random.default_rng(1))
    np.testing.assert_allclose(T, T_flange, atol=1e-9)


def test_board_outside_the_image_is_reported():
    camera = StereoCamera()
    T_flange, T_board = _scene(camera, distance=0.2)  # too close: the board overfills the image
    assert not camera.visible(T_flange, T_board)
    with pytest.raises(BoardNotVisibleError):
        camera.measure_flange(T_flange, T_board, np.random.default_rng(0))


def test_pose_estimates_unbiased_and_spread_grows_with_pixel_noise():
    rng = np.random.default_rng(2)
    spreads = []
    for sigma in (0.05, 0.2, 0.8):
        camera = replace(StereoCamera(), pixel_sigma=sigma)
        T_flange, T_board = _scene(camera)
        e = np.array(
            [
                _pose_error(camera.measure_flange(T_flange, T_board, rng), T_flange)
                for _ in range(150)
            ]
        )
        mean, sd = e.mean(axis=0), e.std(axis=0, ddof=1)
        # unbiased: the mean is within 4 standard errors of zero in every coordinate
        assert np.all(np.abs(mean) < 4 * sd / np.sqrt(len(e)) + 1e-12)
        spreads.append(sd)
    spreads = np.array(spreads)
    assert np.all(spreads[1] > spreads[0]) and np.all(spreads[2] > spreads[1])
    # linear error propagation: the spread scales with the pixel noise (x4 per step, +-30 %)
    np.testing.assert_allclose(spreads[1] / spreads[0], 4.0, rtol=0.3)
    np.testing.assert_allclose(spreads[2] / spreads[1], 4.0, rtol=0.3)
