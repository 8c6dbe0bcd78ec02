"""Reproduction of Shi et al. (2021): MH-series arm, minimal POE error model, stereo camera.

Setup (documented choices; the paper's numbers are not readable): nominal ``mh_series`` (MH50
geometry standing in for the MH80); the true robot has Gaussian DH errors (0.5 mm, 2 mrad per
entry, seed 1). A stereo rig (1280x1024 px, f = 1400 px, baseline 100 mm, 0.1 px dot noise) on the
flange sees a 9x11 dot board (30 mm pitch) on a table; the flange poses come from the images
(projection, triangulation, rigid fit). Poses are planned by IK on the nominal robot around a
reference configuration facing the board. 60 poses for identification, 20 held out (errors
against the true flange poses). The residual weights are the rig's own pose noise, measured by
repeating the measurement 200 times at the reference pose (as one would characterise a real rig).

A second part drops the paper's two known transforms: the rig's own output (camera pose in the
board frame) calibrates the DH errors together with the board pose and the hand–eye transform,
both started at identity (:mod:`calibration.handeye`). They are compared with the true ones after
moving the true joint-1 (theta_offset, d) and joint-6 (theta_offset, d, a, alpha, beta) errors
into them, which is what the identified frames absorb.

Run: ``python -m calibration.experiments.poe_stereo_mh [--out out/poe_stereo_mh]``. The figures need
matplotlib (the ``plots`` extra), imported when the first one is drawn.

Examples
--------
A noise-free rig measures the same flange pose every time: the repeatability is zero.

>>> from dataclasses import replace
>>> nominal = load_robot("mh_series")
>>> camera = replace(StereoCamera(), pixel_sigma=0.0)
>>> board = board_in_front(nominal, camera, Q_REF, 0.7)
>>> flange = true_poses(nominal, Q_REF)[0]
>>> rig_noise(camera, flange, board, np.random.default_rng(0), count=5)
(0.0, 0.0)
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from calibration.calibrate import calibrate, pose_errors
from calibration.experiments.command import ExperimentCommand, write_report
from calibration.handeye import camera_board_model, frames_of
from calibration.measurements import Measurements
from calibration.models import make_model
from calibration.report import error_stats
from calibration.residual import selection_matrix
from calibration.simulate import (
    board_in_front,
    perturbed_robot,
    stereo_camera_board,
    stereo_measurements,
    stereo_poses,
    true_poses,
)
from calibration.stereo import StereoCamera
from plant.catalog import load_robot
from plant.extras import lazy_extra
from plant.robot import frame_to_vector, rpy_to_matrix

plt = lazy_extra("plots", "matplotlib.pyplot")  # Agg backend, imported by the first figure

Q_REF = np.array([0.0, 0.3, 0.0, 0.0, 1.2, 0.0])


def rig_noise(
    camera: StereoCamera,
    T_flange: np.ndarray,
    T_board: np.ndarray,
    rng: np.random.Generator,
    count: int = 200,
) -> tuple[float, float]:
    """Repeatability of the rig: per-axis sd of repeated measurements of one flange pose.

    Parameters
    ----------
    camera : calibration.stereo.StereoCamera
        The rig (its pixel noise).
    T_flange : numpy.ndarray
        The true flange pose, 4x4 [m].
    T_board : numpy.ndarray
        The board pose, 4x4 [m].
    rng : numpy.random.Generator
        Source of the pixel noise.
    count : int, optional
        Repeated measurements (default 200).

    Returns
    -------
    position_sd : float
        RMS over the axes of the per-axis position sd [m].
    rotation_sd : float
        RMS over the axes of the per-axis rotation sd [rad] (small-angle vector of
        ``R_true^T R_measured``).
    """
    errs = []
    for _ in range(count):
        T = camera.measure_flange(T_flange, T_board, rng)
        E = T_flange[:3, :3].T @ T[:3, :3]
        rot = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        errs.append(np.concatenate([T[:3, 3] - T_flange[:3, 3], rot]))
    sd = np.std(errs, axis=0)
    return float(np.sqrt(np.mean(sd[:3] ** 2))), float(np.sqrt(np.mean(sd[3:] ** 2)))


def _joint_offset(robot, i: int, first: bool) -> np.ndarray:
    """``Rz(theta) Tz(d)`` (first joint) or ``Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)`` of
    joint ``i`` at q = 0, as a 4x4."""
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix(0.0, 0.0, robot.theta_offset[i])
    T[:3, 3] = [0.0, 0.0, robot.d[i]]
    if not first:
        T[:3, 3] = T[:3, :3] @ np.array([robot.a[i], 0.0, robot.d[i]])
        T[:3, :3] = T[:3, :3] @ rpy_to_matrix(robot.alpha[i], robot.beta[i], 0.0)
    return T


def unknown_frames(nominal, true, camera, board, q, n_train, sp, sr, rng) -> list[str]:
    """Board pose and hand–eye identified with the DH errors; report lines.

    Parameters
    ----------
    nominal : plant.robot.Robot
        The nominal robot.
    true : plant.robot.Robot
        The true robot.
    camera : calibration.stereo.StereoCamera
        The rig (its true hand–eye transform is what the identified one is compared with).
    board : numpy.ndarray
        The true board pose, 4x4 [m].
    q : numpy.ndarray
        Model joint angles [rad]: the first ``n_train`` for identification, the rest held out
        (measured noise-free).
    n_train : int
        Identification poses.
    sp : float
        Position sigma per axis [m] weighting the residuals.
    sr : float
        Rotation sigma per axis [rad] weighting the residuals.
    rng : numpy.random.Generator
        Source of the pixel noise.

    Returns
    -------
    list of str
        Markdown lines: the fit, the held-out camera pose error, and each frame parameter's
        error against the true frames with the gauge errors moved in, its std and their
        ratio.
    """
    meas = stereo_camera_board(true, camera, board, q[:n_train], rng)
    clean = replace(camera, pixel_sigma=0.0)
    test = stereo_camera_board(true, clean, board, q[n_train:], rng)
    model = camera_board_model(nominal)
    res = calibrate(model, meas, "lm", sigma_position=sp, sigma_rotation=sr)
    W, X = frames_of(model, res.x)
    n = nominal.n
    B = nominal.base
    # what the identified frames stand for: the true ones with the gauge errors moved in
    G1 = _joint_offset(true, 0, True) @ np.linalg.inv(_joint_offset(nominal, 0, True))
    W_eq = B @ np.linalg.inv(G1) @ np.linalg.inv(B) @ board
    G6 = np.linalg.inv(_joint_offset(nominal, n - 1, False)) @ _joint_offset(true, n - 1, False)
    X_eq = G6 @ camera.T_flange_cam
    err = np.r_[frame_to_vector(W) - frame_to_vector(W_eq),
                frame_to_vector(X) - frame_to_vector(X_eq)]
    names = [f"{f}.{p}" for f in ("board", "handeye") for p in
             ("x", "y", "z", "roll", "pitch", "yaw")]
    std = np.array([res.std[res.free.index(nm)] for nm in names])
    dp, dr = pose_errors(model, res.x, test)
    rows = [
        f"| {nm} | {e * 1e3:.3f} | {s * 1e3:.3f} | {e / s:.2f} |"
        for nm, e, s in zip(names, err, std, strict=True)
    ]
    return [
        "## Board pose and hand–eye transform identified (not given)",
        "",
        f"- {n_train} poses of the rig's own output (camera in the board frame), board and "
        "camera started at identity and registered; dropped (absorbed by the frames): "
        f"{', '.join(res.identifiability.dropped)}",
        f"- solver: {res.solver.message}, {res.solver.iterations} iterations; registration: "
        f"{res.registration.method}",
        f"- held-out camera pose error (vs true): position RMS "
        f"{np.sqrt(np.mean(np.sum(dp**2, 1))) * 1e3:.3f} mm, orientation RMS "
        f"{np.sqrt(np.mean(dr**2)) * 1e3:.3f} mrad",
        "",
        "| frame parameter | error [mm or mrad] | std [mm or mrad] | error / std |",
        "|---|---|---|---|",
        *rows,
        "",
        "Warnings: " + ("; ".join(res.warnings) or "none"),
        "",
    ]


def run(out: Path, n_train: int = 60, n_test: int = 20) -> Path:
    """Run the experiment and write the report into ``out``.

    Parameters
    ----------
    out : pathlib.Path
        Output folder (created): ``report.md``, ``parameter_convergence.png``,
        ``pose_errors.png``.
    n_train : int, optional
        Identification poses (default 60).
    n_test : int, optional
        Held-out poses (default 20).

    Returns
    -------
    pathlib.Path
        The ``report.md`` written.

    Raises
    ------
    plant.extras.MissingExtraError
        Without matplotlib (the ``plots`` extra), at the first figure.
    """
    out.mkdir(parents=True, exist_ok=True)
    nominal = load_robot("mh_series")
    rng = np.random.default_rng(1)
    true = perturbed_robot(nominal, rng)
    camera = StereoCamera()
    board = board_in_front(nominal, camera, Q_REF, 0.7)
    sp, sr = rig_noise(camera, true_poses(true, Q_REF)[0], board, rng)
    q = stereo_poses(
        nominal,
        true,
        camera,
        board,
        Q_REF,
        n_train + n_test,
        rng,
        distance=(0.55, 0.9),
        max_tilt=0.8,
        max_roll=0.6,
        max_tries=5000,
    )
    meas = stereo_measurements(true, camera, board, q, rng)
    train = meas.subset(np.arange(n_train))
    q_test = q[n_train:]
    test = Measurements.from_poses(q_test, true_poses(true, q_test), orientation=True)
    rows, results = [], {}
    for kind in ("poe", "dh"):
        model = make_model(kind, nominal, tool=(kind == "dh"))
        res = calibrate(model, train, "lm", sigma_position=sp, sigma_rotation=sr)
        dp0, dr0 = pose_errors(model, np.zeros(model.nx), test)
        dp1, dr1 = pose_errors(model, res.x, test)
        b, a = error_stats(dp0, dr0), error_stats(dp1, dr1)
        results[kind] = (res, dp0, dr0, dp1, dr1)
        rows.append(
            f"| {kind} | {len(res.free)} of {model.nx} | "
            f"{res.identifiability.condition_number:.0f} | {res.solver.iterations} | "
            f"{res.solver.seconds:.4f} | "
            f"{b['rms'] * 1e3:.3f} / {b['max'] * 1e3:.3f} | {a['rms'] * 1e3:.3f} / "
            f"{a['max'] * 1e3:.3f} | {b['rot_rms'] * 1e3:.3f} / {b['rot_max'] * 1e3:.3f} | "
            f"{a['rot_rms'] * 1e3:.3f} / {a['rot_max'] * 1e3:.3f} |"
        )
    res, dp0, dr0, dp1, dr1 = results["poe"]
    model = res.model
    # parameter convergence over the LM iterations
    S = selection_matrix(model, res.free)
    hist = np.array([S @ x for x in res.solver.history_x])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    rad = np.array([u == "rad" for u in model.units])
    axes[0].plot(hist[:, rad] * 1e3, "o-", ms=3)
    axes[0].set_ylabel("angle parameters [mrad]")
    axes[1].plot(hist[:, ~rad] * 1e3, "o-", ms=3)
    axes[1].set_ylabel("length parameters [mm]")
    for ax in axes:
        ax.set_xlabel("LM iteration")
        ax.grid(alpha=0.3)
    fig.suptitle("Shi et al. (2021): minimal POE parameters over the iterations")
    fig.tight_layout()
    fig.savefig(out / "parameter_convergence.png", dpi=110)
    plt.close(fig)
    steps = [float(np.max(np.abs(hist[k + 1] - hist[k]))) for k in range(len(hist) - 1)]
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    idx = np.arange(1, len(dr0) + 1)
    w = 0.4
    axes[0].bar(idx - w / 2, np.linalg.norm(dp0, axis=1) * 1e3, w, label="before", color="tab:red")
    axes[0].bar(idx + w / 2, np.linalg.norm(dp1, axis=1) * 1e3, w, label="after", color="tab:blue")
    axes[0].set_ylabel("position error [mm]")
    axes[1].bar(idx - w / 2, dr0 * 1e3, w, label="before", color="tab:red")
    axes[1].bar(idx + w / 2, dr1 * 1e3, w, label="after", color="tab:blue")
    axes[1].set_ylabel("orientation error [mrad]")
    axes[1].set_xlabel("held-out pose")
    for ax in axes:
        ax.legend()
        ax.grid(alpha=0.3)
    fig.suptitle("Shi et al. (2021): held-out flange pose errors, minimal POE + stereo camera")
    fig.tight_layout()
    fig.savefig(out / "pose_errors.png", dpi=110)
    plt.close(fig)
    lines = [
        "# Reproduction of Shi et al. (2021): MH-series, minimal POE, stereo camera",
        "",
        f"- true robot: `mh_series` + Gaussian DH errors (0.5 mm, 2 mrad), seed 1; "
        f"{n_train} identification poses, {n_test} held out (vs. true poses)",
        f"- stereo rig pose noise at the reference pose (200 repeats): {sp * 1e3:.3f} mm per "
        f"axis, {sr * 1e3:.3f} mrad per axis; used as residual weights",
        f"- joint ranges covered [rad]: {np.round(np.ptp(q, axis=0), 2).tolist()}",
        f"- POE -> robot-file fit: {res.conversion_rms[0] * 1e3:.2g} mm, "
        f"{res.conversion_rms[1] * 1e3:.2g} mrad RMS",
        f"- LM parameter steps (max abs, SI) per iteration: {', '.join(f'{s:.1e}' for s in steps)}",
        "",
        "| model | identified | cond. | iterations | solve [s] | position before RMS / max "
        "[mm] | after | orientation before RMS / max [mrad] | after |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "The `dh` row (standard DH + tool frame) is for comparison: the injected errors are DH "
        "errors, so both models can represent them; the minimal POE model needs no choice of "
        "which parameters to drop (all 30 are identifiable with full-pose data).",
        "",
        "## Identifiability (POE)",
        "",
        res.identifiability.summary(),
        "",
        "![parameter convergence](parameter_convergence.png)",
        "",
        "![pose errors](pose_errors.png)",
        "",
        *unknown_frames(nominal, true, camera, board, q, n_train, sp, sr, rng),
    ]
    return write_report(out, lines)


#: ``python -m calibration.experiments.poe_stereo_mh [--out DIR]``: runs, prints the report.
main = ExperimentCommand(run, __doc__, "out/poe_stereo_mh")


if __name__ == "__main__":
    raise SystemExit(main())
