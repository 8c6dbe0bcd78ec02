"""Validation splits and cross-validation of a calibration.

The unit of every split is the *pose* (:meth:`Measurements.pose_ids`): the rows of one pose (its
targets) are never separated.

- :func:`kfold_splits`: the poses permuted by ``numpy.random.default_rng(seed)`` and cut into
  ``k`` folds of nearly equal size (``numpy.array_split``); every pose is held out exactly once.
- :func:`group_splits`: grouped hold-out by a label column (e.g. ``sweep``): one fold per group
  (leave one group out), or with ``k`` the groups dealt to ``k`` folds, largest first, each to
  the fold with the fewest poses so far (ties: lowest fold). Deterministic, no randomness.

:func:`cross_validate` calibrates on every training part (``strict=False``: a fold whose training
poses cannot identify a parameter is reported with that parameter named, and the parameter stays
nominal in that fold) and predicts the held-out part; the pooled held-out errors have one entry
per pose of the data set.

Examples
--------
Six poses labelled by sweep: k-fold cuts the shuffled poses, grouped hold-out keeps each sweep
together (with ``k = 2``: the largest group ``b`` alone, ``a`` and ``c`` together).

>>> import numpy as np
>>> from calibration.measurements import Measurements
>>> meas = Measurements(np.arange(12.0).reshape(6, 2) / 10, np.zeros((6, 3)),
...                     labels={"sweep": ["a", "a", "b", "b", "b", "c"]})
>>> [rows.tolist() for rows in kfold_splits(meas, 3, seed=0)]
[[2, 3], [4, 5], [0, 1]]
>>> [rows.tolist() for rows in group_splits(meas, "sweep")]
[[0, 1], [2, 3, 4], [5]]
>>> [rows.tolist() for rows in group_splits(meas, "sweep", k=2)]
[[2, 3, 4], [0, 1, 5]]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from calibration.measurements import Measurements


def kfold_splits(meas: Measurements, k: int, seed: int = 0) -> list[np.ndarray]:
    """Held-out row indices of each of ``k`` folds over the poses (see the module docstring).

    Parameters
    ----------
    meas : calibration.measurements.Measurements
        The measurements (their :meth:`~Measurements.pose_ids`).
    k : int
        Number of folds, 2 to the number of poses.
    seed : int, optional
        Seed of the permutation of the poses (default 0).

    Returns
    -------
    list of numpy.ndarray
        Per fold, the held-out row indices (ascending); every row is in exactly one fold.

    Raises
    ------
    ValueError
        When ``k`` is outside 2 to the number of poses (message names ``--folds``).
    """
    ids = meas.pose_ids()
    poses = np.unique(ids)
    if not 2 <= k <= poses.size:
        raise ValueError(f"option --folds: expected 2 to {poses.size} (the poses), got {k}")
    order = np.random.default_rng(seed).permutation(poses)
    return [np.flatnonzero(np.isin(ids, part)) for part in np.array_split(order, k)]


def group_splits(meas: Measurements, column: str, k: int | None = None) -> list[np.ndarray]:
    """Held-out row indices per fold of a grouped hold-out by label ``column``.

    Parameters
    ----------
    meas : calibration.measurements.Measurements
        The measurements.
    column : str
        A text column of ``meas.labels`` (e.g. ``sweep``).
    k : int or None, optional
        Number of folds, 2 to the number of groups; groups are dealt largest first to the
        fold with the fewest poses (default ``None``: one fold per group, in sorted order).

    Returns
    -------
    list of numpy.ndarray
        Per fold, the held-out row indices (ascending).

    Raises
    ------
    ValueError
        When the column is missing or has a single group, or ``k`` is out of range (messages
        name ``--group-by`` / ``--folds``).
    """
    if column not in meas.labels:
        known = ", ".join(meas.labels) or "none"
        raise ValueError(
            f"option --group-by: {meas.source or 'the measurements'} "
            f"{'has' if meas.source else 'have'} no column {column!r} "
            f"(text columns: {known})"
        )
    groups = meas.labels[column]
    names = sorted(np.unique(groups).tolist())
    if len(names) < 2:
        raise ValueError(f"option --group-by: column {column!r} has a single group {names}")
    if k is None:
        return [np.flatnonzero(groups == g) for g in names]
    if not 2 <= k <= len(names):
        raise ValueError(
            f"option --folds: with --group-by {column} expected 2 to {len(names)} (the groups), "
            f"got {k}"
        )
    ids = meas.pose_ids()
    size = {g: np.unique(ids[groups == g]).size for g in names}
    folds: list[list[str]] = [[] for _ in range(k)]
    load = [0] * k
    for g in sorted(names, key=lambda g: (-size[g], g)):
        j = int(np.argmin(load))
        folds[j].append(g)
        load[j] += size[g]
    return [np.flatnonzero(np.isin(groups, f)) for f in folds]


@dataclass
class Fold:
    """One fold: held-out rows, sizes, held-out errors before/after, warnings.

    Parameters
    ----------
    index : int
        Fold number, from 1.
    test_rows : numpy.ndarray
        Held-out row indices of the data set.
    n_train_poses, n_test_poses : int
        Training and held-out poses.
    dp_before, dp_after : numpy.ndarray
        Held-out position errors, predicted - measured, (rows, 3) [m], with the nominal and
        the fold's calibrated parameters.
    dr_before, dr_after : numpy.ndarray or None
        Held-out orientation error angles (rows,) [rad]; ``None`` without orientation.
    warnings : list of str, optional
        The fold calibration's warnings, prefixed with the fold's label.
    label : str, optional
        ``"fold <j>"`` or the group(s) held out.
    """

    index: int
    test_rows: np.ndarray
    n_train_poses: int
    n_test_poses: int
    dp_before: np.ndarray
    dp_after: np.ndarray
    dr_before: np.ndarray | None
    dr_after: np.ndarray | None
    warnings: list[str] = field(default_factory=list)
    label: str = ""


@dataclass
class CrossValidation:
    """All folds and the pooled held-out errors (rows in data order).

    Parameters
    ----------
    folds : list of Fold
        The folds.
    dp_after, dp_before : numpy.ndarray
        Pooled held-out position errors after / before calibration, (N, 3) [m].
    dr_after, dr_before : numpy.ndarray or None
        Pooled held-out orientation error angles (N,) [rad]; ``None`` without orientation.
    description : str
        How the folds were made, in words (e.g. ``"5-fold over poses, seed 0"``).
    """

    folds: list[Fold]
    dp_after: np.ndarray
    dp_before: np.ndarray
    dr_after: np.ndarray | None
    dr_before: np.ndarray | None
    description: str


def cross_validate(
    model,
    meas: Measurements,
    splits: list[np.ndarray],
    description: str,
    labels: list[str] | None = None,
    **calibrate_kwargs,
) -> CrossValidation:
    """Calibrate on each training part and predict its held-out rows (module docstring).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    meas : calibration.measurements.Measurements
        The whole data set.
    splits : list of numpy.ndarray
        Held-out row indices per fold (:func:`kfold_splits`, :func:`group_splits`).
    description : str
        How the folds were made, for the report.
    labels : list of str or None, optional
        One label per fold (default ``None``: ``"fold 1"``, ...).
    **calibrate_kwargs
        Passed to :func:`calibration.calibrate.calibrate` (``strict`` is False).

    Returns
    -------
    CrossValidation
        The folds and the pooled held-out errors.
    """
    from calibration.calibrate import calibrate, pose_errors

    N = meas.count
    dp_a, dp_b = np.full((N, 3), np.nan), np.full((N, 3), np.nan)
    orient = meas.has_orientation
    dr_a = np.full(N, np.nan) if orient else None
    dr_b = np.full(N, np.nan) if orient else None
    folds = []
    ids = meas.pose_ids()
    for j, test_rows in enumerate(splits):
        mask = np.zeros(N, dtype=bool)
        mask[test_rows] = True
        train, test = meas.subset(np.flatnonzero(~mask)), meas.subset(test_rows)
        label = labels[j] if labels else f"fold {j + 1}"
        res = calibrate(model, train, strict=False, **calibrate_kwargs)
        p_b, r_b = pose_errors(model, np.zeros(model.nx), test)
        p_a, r_a = pose_errors(model, res.x, test)
        dp_a[test_rows], dp_b[test_rows] = p_a, p_b
        if orient:
            dr_a[test_rows], dr_b[test_rows] = r_a, r_b
        folds.append(
            Fold(
                j + 1, np.asarray(test_rows), np.unique(ids[~mask]).size,
                np.unique(ids[mask]).size, p_b, p_a, r_b, r_a,
                [f"{label}: {w}" for w in res.warnings], label,
            )
        )
    return CrossValidation(folds, dp_a, dp_b, dr_a, dr_b, description)
