"""Identifiability: closed-form cases, the LDPSO-BT 19-of-24 result, rank-deficient pose sets."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.calibrate import calibrate, check_identifiable
from calibration.identifiability import (
    UnidentifiableError,
    analyse,
    greedy_d_optimal,
    observability_indices,
)
from calibration.models import make_model
from calibration.residual import build_problem
from calibration.simulate import tracker_measurements


def test_observability_indices_closed_form():
    s = np.array([4.0, 2.0, 1.0])
    o = observability_indices(s, n_poses=4)
    assert o["O1"] == pytest.approx(2.0 / 2.0)  # (4*2*1)^(1/3) / sqrt(4)
    assert o["O2"] == pytest.approx(0.25)
    assert o["O3"] == pytest.approx(1.0)
    assert o["O4"] == pytest.approx(0.25)
    assert o["O5"] == pytest.approx(1.0 / 1.75)


def test_named_combinations_on_a_constructed_jacobian():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(30, 3))
    # columns: u, v, w (independent), p = 2*u (only u + p/2... seen), z = 0 (no effect)
    J = np.column_stack([A[:, 0], A[:, 1], A[:, 2], 2.0 * A[:, 0], np.zeros(30)])
    res = analyse(J, ["u", "v", "w", "p", "z"])
    assert res.rank == 3
    assert "z has no effect on the measurements" in res.null_combinations
    pair = [c for c in res.null_combinations if "enter only as" in c]
    assert len(pair) == 1 and ("u + 2·p" in pair[0] or "p + 0.5·u" in pair[0])
    # the null vectors really are null directions of J
    np.testing.assert_allclose(J @ res.null_vectors, 0.0, atol=1e-10)


def test_ldpso_bt_setup_19_of_24_and_which_drop_out(kr5, kr5_noise_free):
    """Flange position only, base known: 19 of the 24 DH errors are identifiable."""
    model = make_model("dh", kr5)
    problem = build_problem(model, kr5_noise_free)
    _, J = problem.residual_jacobian(np.zeros(model.nx))
    res = analyse(J, problem.names, n_poses=kr5_noise_free.count)
    assert res.rank == 19 and len(res.identifiable) == 19 and len(res.dropped) == 5
    combos = set(res.null_combinations)
    assert "alpha6 has no effect on the measurements" in combos
    assert "theta_offset6 has no effect on the measurements" in combos
    text = " | ".join(combos)
    # joints 2 and 3 are parallel: only d2 + d3 is seen
    assert "d2 and d3 enter only as d2 + d3" in text or "d3 and d2 enter only as d3 + d2" in text
    # two link-5/6 combinations; their coefficient is d6 = 0.115 m
    assert ("a5 + 0.115·theta_offset5" in text) or ("theta_offset5 + 8.696·a5" in text)
    assert ("d5 - 0.115·alpha5" in text) or ("alpha5 - 8.696·d5" in text)
    np.testing.assert_allclose(J @ res.null_vectors, 0.0, atol=1e-9)


def test_rank_deficient_pose_set_names_the_parameters(kr5, kr5_true):
    rng = np.random.default_rng(1)
    q = kr5.random_configurations(30, rng)
    q[:, 3] = 0.4  # joint 4 never moves
    meas = tracker_measurements(kr5_true, q, 1e-5, rng)
    model = make_model("dh", kr5)
    with pytest.raises(UnidentifiableError) as err:
        check_identifiable(model, meas)
    msg = str(err.value)
    assert "identify only" in msg and "not identifiable with these poses" in msg
    assert "theta_offset4" in msg or "theta_offset5" in msg


def test_too_few_poses_is_an_error(kr5, kr5_true):
    rng = np.random.default_rng(2)
    meas = tracker_measurements(kr5_true, kr5.random_configurations(4, rng), 1e-5, rng)
    with pytest.raises(UnidentifiableError, match="the 4 poses identify only 12 of the 19"):
        calibrate(make_model("dh", kr5), meas)


def test_greedy_d_optimal_beats_random_selection(kr5, kr5_true):
    rng = np.random.default_rng(3)
    meas = tracker_measurements(kr5_true, kr5.random_configurations(120, rng), 0.0, rng)
    model = make_model("dh", kr5)
    problem = build_problem(model, meas)
    _, J = problem.residual_jacobian(np.zeros(model.nx))
    ident = analyse(J, problem.names).identifiable_index
    Js = J[:, ident] / np.linalg.norm(J[:, ident], axis=0)
    blocks = [Js[3 * i : 3 * i + 3] for i in range(meas.count)]
    chosen = greedy_d_optimal(blocks, 15)
    assert len(set(chosen)) == 15

    def logdet(idx):
        B = np.vstack([blocks[i] for i in idx])
        return np.linalg.slogdet(B.T @ B)[1]

    random_best = max(logdet(rng.choice(meas.count, 15, replace=False)) for _ in range(50))
    assert logdet(chosen) > random_best


def test_select_poses_returns_distinct_identifying_poses(kr5, kr5_true):
    from calibration.calibrate import select_poses

    rng = np.random.default_rng(11)
    cand = tracker_measurements(kr5_true, kr5.random_configurations(60, rng), 0.0, rng)
    model = make_model("dh", kr5)
    idx = select_poses(model, cand, 10)
    assert len(set(idx.tolist())) == 10
    check_identifiable(model, cand.subset(idx))  # 10 chosen poses identify all 19
