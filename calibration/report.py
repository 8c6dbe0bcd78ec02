"""Calibration report: Markdown + PNG (errors in mm and mrad, identifiability, convergence).

Every set of poses the run has (training, held-out, a separate test file, cross-validation) is
reported before and after calibration, as the position error norm of each measured point in mm
and the orientation error angle in mrad and degrees; the training residuals both weighted (by
the instrument sigmas: about 1 when the sigmas describe the noise) and unweighted.

Examples
--------
The error statistics of two points, one 3-4-5 mm off, one exact:

>>> import numpy as np
>>> dp = np.array([[0.003, 0.0, 0.004], [0.0, 0.0, 0.0]])
>>> {k: round(v, 6) for k, v in set_errors(dp, np.array([0.001, 0.002])).items()}
{'pos_rms_mm': 3.535534, 'pos_max_mm': 5.0, 'rot_rms_mrad': 1.581139, 'rot_max_mrad': 2.0}
>>> round(error_stats(dp, None)["max_z"], 6)
0.004
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibration.calibrate import CalibrationResult, pose_errors
from calibration.measurements import Measurements
from calibration.validation import CrossValidation
from plant.chain_robot import ChainRobot
from plant.extras import lazy_extra

plt = lazy_extra("plots", "matplotlib.pyplot")  # Agg backend


def error_stats(dp: np.ndarray, dr: np.ndarray | None) -> dict[str, float]:
    """RMS / max of the position error norm, per-axis maxima and RMS / max angle, in SI units.

    Parameters
    ----------
    dp : numpy.ndarray
        Position errors, (N, 3) [m].
    dr : numpy.ndarray or None
        Orientation error angles, (N,) [rad], or ``None``.

    Returns
    -------
    dict of str to float
        ``rms``, ``max`` of the norm [m]; ``max_x``, ``max_y``, ``max_z`` of ``|X|, |Y|,
        |Z|`` [m]; with ``dr`` also ``rot_rms``, ``rot_max`` [rad].
    """
    norm = np.linalg.norm(dp, axis=1)
    out = {
        "rms": float(np.sqrt(np.mean(norm**2))),
        "max": float(np.max(norm)),
        "max_x": float(np.max(np.abs(dp[:, 0]))),
        "max_y": float(np.max(np.abs(dp[:, 1]))),
        "max_z": float(np.max(np.abs(dp[:, 2]))),
    }
    if dr is not None:
        out["rot_rms"] = float(np.sqrt(np.mean(dr**2)))
        out["rot_max"] = float(np.max(dr))
    return out


def plot_xyz_errors(before: np.ndarray, after: np.ndarray, path: Path, title: str) -> Path:
    """X/Y/Z position errors per held-out pose, before and after (the LDPSO-BT paper's Figs. 2–4).

    Parameters
    ----------
    before, after : numpy.ndarray
        Position errors before and after calibration, (N, 3) [m] (plotted in mm).
    path : pathlib.Path
        The PNG to write.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    plant.extras.MissingExtraError
        Without matplotlib (the ``plots`` extra).
    """
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    idx = np.arange(1, before.shape[0] + 1)
    for k, axis in enumerate("XYZ"):
        axes[k, 0].plot(idx, before[:, k] * 1e3, "o-", color="tab:red", ms=3)
        axes[k, 0].set_ylabel(f"{axis} error [mm]")
        axes[k, 1].plot(idx, after[:, k] * 1e3, "o-", color="tab:blue", ms=3)
    axes[0, 0].set_title("before calibration")
    axes[0, 1].set_title("after calibration")
    for ax in axes[-1]:
        ax.set_xlabel("held-out pose")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_convergence(
    histories: dict[str, list[float]], path: Path, title: str, ylabel: str = "cost 1/2 ||r||^2"
) -> Path:
    """Cost (or any figure) per iteration, log scale, one line per solver.

    Parameters
    ----------
    histories : dict of str to list of float
        Label to the values per iteration (empty lists are skipped).
    path : pathlib.Path
        The PNG to write.
    title : str
        Figure title.
    ylabel : str, optional
        Axis label (default the cost ``1/2 ||r||^2``).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    plant.extras.MissingExtraError
        Without matplotlib (the ``plots`` extra).
    """
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, h in histories.items():
        if len(h):
            ax.semilogy(np.arange(len(h)), np.maximum(h, 1e-300), label=label)
    ax.set_xlabel("iteration")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def set_errors(dp: np.ndarray, dr: np.ndarray | None) -> dict[str, float]:
    """Position RMS/max of the error norm in mm, orientation RMS/max in mrad.

    Parameters
    ----------
    dp : numpy.ndarray
        Position errors, (N, 3) [m].
    dr : numpy.ndarray or None
        Orientation error angles, (N,) [rad], or ``None``.

    Returns
    -------
    dict of str to float
        ``pos_rms_mm``, ``pos_max_mm`` [mm], ``rot_rms_mrad``, ``rot_max_mrad`` [mrad]
        (NaN without ``dr``).
    """
    norm = np.linalg.norm(dp, axis=1)
    out = {"pos_rms_mm": _rms(norm) * 1e3, "pos_max_mm": float(np.max(norm)) * 1e3}
    out["rot_rms_mrad"] = _rms(dr) * 1e3 if dr is not None else float("nan")
    out["rot_max_mrad"] = float(np.max(dr)) * 1e3 if dr is not None else float("nan")
    return out


def _rot(v: float) -> str:
    return "–" if np.isnan(v) else f"{v:.4g} ({np.degrees(v * 1e-3):.4g}°)"


def _error_row(label: str, poses: int, before: dict, after: dict) -> str:
    return (
        f"| {label} | {poses} | {before['pos_rms_mm']:.4g} | {before['pos_max_mm']:.4g} | "
        f"{after['pos_rms_mm']:.4g} | {after['pos_max_mm']:.4g} | {_rot(before['rot_rms_mrad'])} | "
        f"{_rot(after['rot_rms_mrad'])} |"
    )


ERROR_HEADER = [
    "| poses | count | before RMS [mm] | before max [mm] | after RMS [mm] | after max [mm] | "
    "before orientation RMS [mrad (deg)] | after orientation RMS [mrad (deg)] |",
    "|---|---|---|---|---|---|---|---|",
]


def error_summary(result: CalibrationResult, sets: dict[str, Measurements]) -> dict[str, dict]:
    """Before/after :func:`set_errors` of every non-empty named set.

    Parameters
    ----------
    result : calibration.calibrate.CalibrationResult
        The calibration (before: the nominal, ``x = 0``; after: ``result.x``).
    sets : dict of str to calibration.measurements.Measurements
        Label to measurements (training, held-out, test file...).

    Returns
    -------
    dict of str to dict
        Per non-empty set: ``{"poses": int, "before": dict, "after": dict}``.
    """
    zero = np.zeros(result.model.nx)
    out = {}
    for label, m in sets.items():
        if m.count:
            out[label] = {
                "poses": m.pose_count,
                "before": set_errors(*pose_errors(result.model, zero, m)),
                "after": set_errors(*pose_errors(result.model, result.x, m)),
            }
    return out


def _per_pose(result: CalibrationResult, m: Measurements, label: str) -> list[str]:
    zero = np.zeros(result.model.nx)
    dp0, dr0 = pose_errors(result.model, zero, m)
    dp1, dr1 = pose_errors(result.model, result.x, m)
    ids = m.pose_ids()
    lines = [
        f"## Per pose ({label})",
        "",
        "| row | pose | target | before [mm] | after [mm] | before [mrad] | after [mrad] |",
        "|---|---|---|---|---|---|---|",
    ]
    tgt = m.labels.get("target")
    for k in range(m.count):
        rb = "–" if dr0 is None else f"{dr0[k] * 1e3:.4g}"
        ra = "–" if dr1 is None else f"{dr1[k] * 1e3:.4g}"
        lines.append(
            f"| {k + 1} | {ids[k]} | {'' if tgt is None else tgt[k]} | "
            f"{np.linalg.norm(dp0[k]) * 1e3:.4g} | {np.linalg.norm(dp1[k]) * 1e3:.4g} | "
            f"{rb} | {ra} |"
        )
    return lines + [""]


def _cv_lines(cv: CrossValidation) -> list[str]:
    lines = [
        f"## Cross-validation ({cv.description})",
        "",
        "Each pose is held out exactly once; the calibration is repeated on the other poses.",
        "",
        "| fold | training poses | held-out poses | before RMS [mm] | after RMS [mm] | "
        "after max [mm] | after orientation RMS [mrad] |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in cv.folds:
        b, a = set_errors(f.dp_before, f.dr_before), set_errors(f.dp_after, f.dr_after)
        rot = "–" if np.isnan(a["rot_rms_mrad"]) else f"{a['rot_rms_mrad']:.4g}"
        lines.append(
            f"| {f.label} | {f.n_train_poses} | {f.n_test_poses} | {b['pos_rms_mm']:.4g} | "
            f"{a['pos_rms_mm']:.4g} | {a['pos_max_mm']:.4g} | {rot} |"
        )
    pb, pa = set_errors(cv.dp_before, cv.dr_before), set_errors(cv.dp_after, cv.dr_after)
    lines += [
        "",
        f"- pooled held-out: before RMS {pb['pos_rms_mm']:.4g} mm, after RMS "
        f"{pa['pos_rms_mm']:.4g} mm (max {pa['pos_max_mm']:.4g} mm)"
        + (
            ""
            if np.isnan(pa["rot_rms_mrad"])
            else f", orientation RMS [mrad (deg)] {_rot(pa['rot_rms_mrad'])}"
        ),
        "",
    ]
    warn = [w for f in cv.folds for w in f.warnings]
    if warn:
        lines += ["Fold warnings:", ""] + [f"- {w}" for w in warn] + [""]
    return lines


def residual_lines(result: CalibrationResult, train: Measurements) -> list[str]:
    """Weighted and unweighted training residuals, as report lines.

    Parameters
    ----------
    result : calibration.calibrate.CalibrationResult
        The calibration.
    train : calibration.measurements.Measurements
        The training measurements.

    Returns
    -------
    list of str
        Markdown list lines: the sigmas [mm, mrad], the weighted RMS per equation (about 1
        when the sigmas describe the noise) and the unweighted RMS per axis [mm, mrad].
    """
    r = result.problem.residual(result.solver.x)
    dp, dr = pose_errors(result.model, result.x, train)
    weighted = float(np.sqrt(float(r @ r) / max(result.problem.equations, 1)))
    lines = [
        f"- instrument sigmas (weights): position {result.sigma_position * 1e3:.4g} mm, rotation "
        f"{result.sigma_rotation * 1e3:.4g} mrad per axis",
        f"- training residual, weighted RMS per equation: {weighted:.4g} (about 1 when the sigmas "
        "describe the noise)",
        f"- training residual, unweighted: position RMS per axis {_rms(dp) * 1e3:.4g} mm"
        + (
            ""
            if dr is None
            else f", orientation RMS per axis {_rms(dr) / np.sqrt(3) * 1e3:.4g} mrad"
        ),
    ]
    return lines


def write_report(
    result: CalibrationResult,
    train: Measurements,
    test: Measurements,
    out_dir: str | Path,
    robot_file: Path | None = None,
    truth: np.ndarray | None = None,
    test_file: Measurements | None = None,
    cv: CrossValidation | None = None,
) -> Path:
    """Write ``report.md``, ``errors.png`` and ``convergence.png`` into ``out_dir``.

    Parameters
    ----------
    result : calibration.calibrate.CalibrationResult
        The calibration.
    train : calibration.measurements.Measurements
        The training measurements.
    test : calibration.measurements.Measurements
        The held-out part of the measurements (may be empty).
    out_dir : str or pathlib.Path
        Output folder (created).
    robot_file : pathlib.Path or None, optional
        The calibrated robot file written, named in the report (default ``None``).
    truth : numpy.ndarray or None, optional
        The true model error vector, adds a column (default ``None``).
    test_file : calibration.measurements.Measurements or None, optional
        A separate measurement file to validate on (default ``None``).
    cv : calibration.validation.CrossValidation or None, optional
        A cross-validation (default ``None``).

    Returns
    -------
    pathlib.Path
        The ``report.md`` written.

    Raises
    ------
    plant.extras.MissingExtraError
        Without matplotlib (the ``plots`` extra).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = result.model
    sol = result.solver
    lines = [
        f"# Calibration report: {model.robot.name}, model {model.kind}, method {result.method}",
        "",
    ]
    if result.warnings or (cv and any(f.warnings for f in cv.folds)):
        lines += ["## Warnings", ""] + [f"- **{w}**" for w in result.warnings]
        if cv:
            lines += [f"- {w}" for f in cv.folds for w in f.warnings]
        lines.append("")
    lines += [
        f"- measurements: {train.source or 'in memory'}"
        + (f" (sha256 {train.sha256[:16]}…)" if train.sha256 else "")
        + f"; {train.pose_count} training poses ({train.count} rows), {test.pose_count} held-out "
        f"poses; orientation {'yes' if train.has_orientation else 'no'}",
        f"- solver: {sol.message}; converged: {'yes' if sol.converged else 'NO'}; "
        f"{sol.iterations} iterations, {sol.evaluations} residual evaluations, "
        f"{sol.seconds:.4f} s (model build {result.problem.build_seconds:.3f} s)",
        f"- training cost 1/2||r||^2: {sol.cost:.6g}",
    ]
    if isinstance(model.robot, ChainRobot):
        lines.append(
            f"- URDF chain {model.robot.link_names[0]} -> {model.robot.tip}, joints "
            + ", ".join(f"{i + 1} `{name}`" for i, name in enumerate(model.robot.joint_names))
            + " (the numbers of the parameter names)"
        )
    if result.registration is not None:
        reg = result.registration
        lines.append(
            f"- registration of the free base/tool frames: {reg.method}; position RMS "
            f"{reg.rms_before * 1e3:.4g} mm with the nominal frames, {reg.rms_after * 1e3:.4g} mm "
            "after (joints nominal)"
        )
    if result.bounds is not None:
        lines.append("- search box: " + ", ".join(
            f"{n} [{lo:.4g}, {hi:.4g}]"
            for n, lo, hi in zip(result.free, *result.bounds, strict=True)
        ))
    lines += residual_lines(result, train)
    if robot_file is not None:
        lines.append(f"- calibrated robot file: `{robot_file.name}`")
    if result.conversion_rms is not None:
        how = "joint origins (exact)" if isinstance(result.robot, ChainRobot) else "fit"
        lines.append(
            f"- POE -> robot-file {how}: pose RMS {result.conversion_rms[0] * 1e3:.3g} mm, "
            f"{result.conversion_rms[1] * 1e3:.3g} mrad"
        )
    sets = {"training": train, "held-out": test}
    if test_file is not None:
        sets[f"test file {Path(test_file.source).name}"] = test_file
    summary = error_summary(result, sets)
    lines += ["", "## Errors before and after calibration", "", *ERROR_HEADER]
    for label, e in summary.items():
        lines.append(_error_row(label, e["poses"], e["before"], e["after"]))
    lines += ["", "Position: norm of the error of each measured point. Orientation: rotation "
              "angle between measured and predicted tool frames.", ""]
    if cv is not None:
        lines += _cv_lines(cv)
    shown = train
    if test.count:
        shown = test
    if test_file is not None and test_file.count:
        shown = test_file
    shown_label = (
        "test file" if shown is test_file else "held-out" if shown is test else "training"
    )
    lines += _per_pose(result, shown, shown_label)
    dp0, _ = pose_errors(model, np.zeros(model.nx), shown)
    dp1, _ = pose_errors(model, result.x, shown)
    plot_xyz_errors(dp0, dp1, out / "errors.png",
                    f"{model.robot.name}: {shown_label} position errors ({result.method})")
    lines += [f"![{shown_label} X/Y/Z errors](errors.png)", ""]
    lines += [
        "## Identifiability (training poses, identification Jacobian at the nominal)",
        "",
        result.identifiability.summary(),
        "",
    ]
    sd_res = np.sqrt(np.maximum(np.diag(result.covariance), 0.0))
    sd = result.std if result.std is not None else sd_res
    lines += [
        "## Estimated parameters (identifiable set)",
        "",
        "| parameter | estimate | std (instrument sigmas) | std (residual variance) | unit |"
        + (" true |" if truth is not None else ""),
        "|---|---|---|---|---|" + ("---|" if truth is not None else ""),
    ]
    xf = result.x_free()
    for k, name in enumerate(result.free):
        unit = model.units[model.names.index(name)]
        row = f"| {name} | {xf[k]:.6g} | {sd[k]:.3g} | {sd_res[k]:.3g} | {unit} |"
        if truth is not None:
            row += f" {truth[model.names.index(name)]:.6g} |"
        lines.append(row)
    lines += ["", "![convergence](convergence.png)", ""]
    plot_convergence(
        {result.method: sol.history_cost},
        out / "convergence.png",
        f"{model.robot.name}: {result.method} convergence",
    )
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
