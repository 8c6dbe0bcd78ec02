"""Validation splits, cross-validation and the identifiability warnings of a training set."""

from __future__ import annotations

import re

import numpy as np
import pytest

from calibration.calibrate import (
    STD_WARN_ANGLE,
    STD_WARN_LENGTH,
    calibrate,
    pose_errors,
)
from calibration.identifiability import UnidentifiableError
from calibration.measurements import Measurements
from calibration.models import make_model
from calibration.simulate import tracker_measurements
from calibration.validation import cross_validate, group_splits, kfold_splits


def _multi(n_poses: int, per_pose: int) -> Measurements:
    rng = np.random.default_rng(0)
    q = np.repeat(rng.uniform(-1, 1, (n_poses, 6)), per_pose, axis=0)
    sweep = np.repeat([f"s{i % 4}" for i in range(n_poses)], per_pose)
    return Measurements(q, np.zeros((q.shape[0], 3)), labels={"sweep": sweep})


def _covers_once(meas: Measurements, splits: list[np.ndarray]) -> None:
    rows = np.concatenate(splits)
    assert np.array_equal(np.sort(rows), np.arange(meas.count))  # every row held out once
    ids = meas.pose_ids()
    for s in splits:  # the rows of a pose stay together
        assert set(np.flatnonzero(np.isin(ids, ids[s]))) == set(s)


def test_kfold_is_deterministic_and_holds_every_pose_out_once():
    meas = _multi(17, 3)
    a, b = kfold_splits(meas, 5, seed=3), kfold_splits(meas, 5, seed=3)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    _covers_once(meas, a)
    sizes = sorted(np.unique(meas.pose_ids()[s]).size for s in a)
    assert sizes == [3, 3, 3, 4, 4]
    assert not all(np.array_equal(x, y) for x, y in zip(a, kfold_splits(meas, 5, 4), strict=True))
    with pytest.raises(ValueError, match="--folds: expected 2 to 17"):
        kfold_splits(meas, 18)


def test_grouped_splits_leave_groups_out_and_balance_k_folds():
    meas = _multi(18, 2)
    logo = group_splits(meas, "sweep")
    assert len(logo) == 4
    _covers_once(meas, logo)
    for s in logo:
        assert np.unique(meas.labels["sweep"][s]).size == 1
    two = group_splits(meas, "sweep", 2)
    _covers_once(meas, two)
    # groups of 5, 5, 4, 4 poses: largest first, each to the lighter fold -> 9 and 9
    assert sorted(np.unique(meas.pose_ids()[s]).size for s in two) == [9, 9]
    assert group_splits(meas, "sweep", 2)[0].tolist() == two[0].tolist()
    with pytest.raises(ValueError, match="no column 'joint'.*sweep"):
        group_splits(meas, "joint")


@pytest.fixture(scope="module")
def sweeps(kr5, kr5_true):
    """30 poses with joint 4 at 0.3 rad, and a 'j4' sweep of 6 poses that moves it."""
    rng = np.random.default_rng(0)
    q = kr5.random_configurations(36, rng)
    q[:30, 3] = 0.3
    m = tracker_measurements(kr5_true, q, 1e-5, rng)
    return Measurements(m.q, m.position, labels={"sweep": ["random"] * 30 + ["j4"] * 6})


def test_a_fold_that_loses_a_parameter_is_warned_about_by_name(kr5, sweeps):
    model = make_model("dh", kr5)
    with pytest.raises(UnidentifiableError, match=r"not identifiable with these poses: d2, a3"):
        calibrate(model, sweeps.subset(np.arange(30)), sigma_position=1e-5)
    splits = group_splits(sweeps, "sweep")
    cv = cross_validate(model, sweeps, splits, "by sweep", ["j4", "random"],
                        sigma_position=1e-5)
    j4 = cv.folds[0]
    assert j4.n_test_poses == 6 and j4.n_train_poses == 30
    assert any("not identifiable with these poses" in w and "a3" in w for w in j4.warnings)
    assert np.all(np.isfinite(cv.dp_after))  # every pose predicted once


def test_parameter_std_warning_matches_a_finite_difference_covariance(kr5, kr5_true):
    """Poses in a small joint range: the warned std (instrument sigma) equals sigma^2 (J^T J)^-1
    from a central-difference Jacobian of the predicted positions."""
    rng = np.random.default_rng(1)
    sigma = 1e-5
    q = kr5.random_configurations(25, rng) * 0.05 + np.array([0, -1.0, 1.0, 0, 0.5, 0])
    meas = tracker_measurements(kr5_true, q, sigma, rng)
    model = make_model("dh", kr5)
    res = calibrate(model, meas, sigma_position=sigma, strict=False)
    h = 1e-7
    cols = []
    for name in res.free:
        k = model.names.index(name)
        e = np.zeros(model.nx)
        e[k] = h
        plus = pose_errors(model, res.x + e, meas)[0]
        minus = pose_errors(model, res.x - e, meas)[0]
        cols.append(((plus - minus) / (2 * h)).ravel())
    J = np.array(cols).T
    std_fd = sigma * np.sqrt(np.diag(np.linalg.inv(J.T @ J)))
    np.testing.assert_allclose(res.std, std_fd, rtol=1e-3)
    warning = next(w for w in res.warnings if "weakly identifiable" in w)
    for name, s in zip(res.free, std_fd, strict=True):
        unit = model.units[model.names.index(name)]
        limit = STD_WARN_ANGLE if unit == "rad" else STD_WARN_LENGTH
        assert bool(re.search(rf"[ :]{name} \(std", warning)) == (s > limit)


def test_estimated_sigmas_recover_the_simulated_instrument_noise(kr5, kr5_true):
    """Variance components from the residuals: the simulated per-axis noise (0.1 mm, 0.5 mrad)
    comes back within 15 % although the fit starts with sigmas 10x off in ratio."""
    from scipy.spatial.transform import Rotation

    from calibration.simulate import true_poses

    rng = np.random.default_rng(4)
    sp, sr = 1e-4, 5e-4
    q = kr5.random_configurations(60, rng)
    T = true_poses(kr5_true, q)
    T[:, :3, 3] += rng.normal(0, sp, (60, 3))
    T[:, :3, :3] = T[:, :3, :3] @ Rotation.from_rotvec(rng.normal(0, sr, (60, 3))).as_matrix()
    meas = Measurements.from_poses(q, T, True)
    res = calibrate(make_model("dh", kr5), meas, sigma_position=1e-5, sigma_rotation=1e-3,
                    estimate_sigma=True)
    assert res.sigma_position == pytest.approx(sp, rel=0.15)
    assert res.sigma_rotation == pytest.approx(sr, rel=0.15)


def test_the_warning_names_only_what_is_beyond_its_limit(kr5):
    from types import SimpleNamespace

    from calibration.calibrate import COND_WARN, parameter_warnings

    model = make_model("dh", kr5)
    free = model.names[:2]
    large_std = np.array([10 * STD_WARN_ANGLE + 10 * STD_WARN_LENGTH, 0.0])
    (warning,) = parameter_warnings(model, free, large_std, SimpleNamespace(condition_number=193))
    assert "condition number" not in warning and f"{free[0]} (std" in warning
    (warning,) = parameter_warnings(
        model, free, np.zeros(2), SimpleNamespace(condition_number=2 * COND_WARN)
    )
    assert f"condition number {2 * COND_WARN:.3g} (warning above {COND_WARN:g})" in warning
    assert "std" not in warning
    assert parameter_warnings(model, free, np.zeros(2), SimpleNamespace(condition_number=193)) == []
