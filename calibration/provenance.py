"""Provenance of a calibrated robot file: which data, model, method and residuals produced it.

Written as the robot file's ``[calibration]`` table (:func:`plant.catalog.save_robot`)::

    [calibration]
    date = "2026-01-01T12:00:00Z"        # UTC
    robocosim_version = "0.1.0"
    nominal_robot = "kr5_arc"
    data_file = "meas.csv"               # name, and the sha256 of its bytes
    data_sha256 = "..."
    model = "dh"; method = "lm"; converged = true
    free_parameters = ["a1", ...]
    sigma_position_m = 5e-05; sigma_rotation_rad = 0.0002
    [calibration.residuals.training]     # per set: poses, before/after RMS [mm] and [mrad]
    poses = 25; before_rms_mm = 2.7; after_rms_mm = 0.29; ...

Examples
--------
A planar arm whose first link is 10 mm longer than nominal: before calibration every measured
point is off by exactly those 10 mm (along link 1), after it by nothing.

>>> import numpy as np
>>> from plant.catalog import load_robot
>>> from calibration.calibrate import calibrate
>>> from calibration.models import dh_model
>>> from calibration.report import error_summary
>>> from calibration.simulate import tracker_measurements
>>> model = dh_model(load_robot("planar2"))
>>> x = np.zeros(model.nx)
>>> x[model.names.index("a1")] = 0.01
>>> true = model.calibrated_robot(x)
>>> q = true.random_configurations(10, np.random.default_rng(0))
>>> meas = tracker_measurements(true, q, 0.0, np.random.default_rng(1))
>>> result = calibrate(model, meas, sigma_position=1e-5)
>>> table = provenance(result, meas, error_summary(result, {"training": meas}))
>>> table["nominal_robot"], table["model"], table["method"], table["converged"]
('planar2', 'dh', 'lm', True)
>>> training = table["residuals"]["training"]
>>> training["poses"], round(training["before_rms_mm"], 6), round(training["after_rms_mm"], 6)
(10, 10.0, 0.0)
"""

from __future__ import annotations

import datetime
import math
from importlib import metadata
from pathlib import Path

from calibration.calibrate import CalibrationResult
from calibration.measurements import Measurements


def robocosim_version() -> str:
    """The installed robocosim version.

    Returns
    -------
    str
        The version of the installed distribution, or ``"unknown"`` when robocosim is not
        installed as a package.
    """
    try:
        return metadata.version("robocosim")
    except metadata.PackageNotFoundError:
        return "unknown"


def _clean(d: dict) -> dict:
    return {k: v for k, v in d.items() if not (isinstance(v, float) and math.isnan(v))}


def provenance(
    result: CalibrationResult,
    meas: Measurements,
    sets: dict[str, dict],
    extra: dict | None = None,
) -> dict:
    """The ``[calibration]`` table of a calibrated robot file (module docstring).

    Parameters
    ----------
    result : calibration.calibrate.CalibrationResult
        The calibration.
    meas : calibration.measurements.Measurements
        All measurements read (their file name and sha256 are recorded).
    sets : dict of str to dict
        Per set of poses, its before/after errors, from
        :func:`calibration.report.error_summary`; labels with spaces get underscores.
    extra : dict or None, optional
        Further entries (e.g. ``test_file``, ``cross_validation``), added last (default
        ``None``).

    Returns
    -------
    dict
        The table: date (UTC), version, nominal robot, data file and hash, model, method,
        convergence, free parameters, sigmas [m, rad], warnings and the residuals per set
        (RMS/max in mm and mrad; NaN entries left out).
    """
    residuals = {}
    for label, e in sets.items():
        residuals[label.replace(" ", "_")] = _clean(
            {
                "poses": int(e["poses"]),
                "before_rms_mm": e["before"]["pos_rms_mm"],
                "after_rms_mm": e["after"]["pos_rms_mm"],
                "after_max_mm": e["after"]["pos_max_mm"],
                "before_rot_rms_mrad": e["before"]["rot_rms_mrad"],
                "after_rot_rms_mrad": e["after"]["rot_rms_mrad"],
            }
        )
    table = {
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "robocosim_version": robocosim_version(),
        "nominal_robot": result.model.robot.name,
        "data_file": Path(meas.source).name if meas.source else "",
        "data_sha256": meas.sha256,
        "model": result.model.kind,
        "method": result.method,
        "converged": bool(result.solver.converged),
        "solver_message": result.solver.message,
        "free_parameters": list(result.free),
        "sigma_position_m": float(result.sigma_position),
        "sigma_rotation_rad": float(result.sigma_rotation),
        "warnings": list(result.warnings),
        "residuals": residuals,
    }
    if extra:
        table.update(extra)
    return table
