"""Hand–eye transform and board pose identified with the joint geometry (Shi et al. 2021 without its
two known transforms). Truth: the simulated true robot, board and camera mounting."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibration.calibrate import calibrate, pose_errors
from calibration.handeye import camera_board_model, frames_of
from calibration.simulate import board_in_front, perturbed_robot, stereo_camera_board, stereo_poses
from calibration.stereo import StereoCamera
from plant.catalog import load_robot
from plant.robot import frame_to_vector

Q_REF = np.array([0.0, 0.3, 0.0, 0.0, 1.2, 0.0])
FRAME = ("x", "y", "z", "roll", "pitch", "yaw")


@pytest.fixture(scope="module")
def cell():
    nominal = load_robot("mh_series")
    rng = np.random.default_rng(1)
    true = perturbed_robot(nominal, rng)
    # the six gauge parameters (theta_offset1, d1 with the board; joint 6 with the camera) carry
    # no error, so the identified frames are directly comparable with the true ones
    true = replace(
        true,
        theta_offset=np.r_[0.0, true.theta_offset[1:5], 0.0],
        d=np.r_[nominal.d[0], true.d[1:5], nominal.d[5]],
        a=np.r_[true.a[:5], nominal.a[5]],
        alpha=np.r_[true.alpha[:5], nominal.alpha[5]],
    )
    camera = StereoCamera()
    board = board_in_front(nominal, camera, Q_REF, 0.7)
    q = stereo_poses(nominal, true, camera, board, Q_REF, 40, rng, distance=(0.55, 0.9),
                     max_tilt=0.8, max_roll=0.6, max_tries=5000)
    return nominal, true, camera, board, q


@pytest.mark.slow
@pytest.mark.parametrize("pixel_sigma", [0.0, 0.1])
def test_hand_eye_and_board_are_recovered_within_their_std(cell, pixel_sigma):
    nominal, true, camera, board, q = cell
    rng = np.random.default_rng(2)
    cam = replace(camera, pixel_sigma=pixel_sigma)
    meas = stereo_camera_board(true, cam, board, q[:30], rng)
    test = stereo_camera_board(true, replace(cam, pixel_sigma=0.0), board, q[30:], rng)
    model = camera_board_model(nominal)  # board and hand-eye start at identity
    res = calibrate(model, meas, sigma_position=3.6e-4, sigma_rotation=4.8e-4,
                    estimate_sigma=pixel_sigma > 0)
    assert {"theta_offset1", "d1", "theta_offset6", "d6", "a6", "alpha6"} <= set(
        res.identifiability.dropped)
    assert not {f"{f}.{p}" for f in ("board", "handeye") for p in FRAME} & set(
        res.identifiability.dropped)
    W, X = frames_of(model, res.x)
    err = np.r_[frame_to_vector(W) - frame_to_vector(board),
                frame_to_vector(X) - frame_to_vector(camera.T_flange_cam)]
    names = [f"board.{p}" for p in FRAME] + [f"handeye.{p}" for p in FRAME]
    std = np.array([res.std[res.free.index(n)] for n in names])
    dp, dr = pose_errors(model, res.x, test)
    if pixel_sigma == 0.0:
        assert np.abs(err).max() < 1e-7
        assert np.abs(dp).max() < 1e-8 and dr.max() < 1e-8
    else:
        assert np.all(np.abs(err) < 4.0 * std), dict(zip(names, err / std, strict=True))
        dp0, _ = pose_errors(model, np.zeros(model.nx), test)
        assert np.sqrt(np.mean(dp**2)) < 1e-3 < np.sqrt(np.mean(dp0**2))
