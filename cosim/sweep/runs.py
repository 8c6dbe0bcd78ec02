"""What one sweep run does, per kind: run it, write its files into a directory, return metrics.

Each runner takes the resolved run (``RunSpec.to_dict()``) and an empty directory, writes its
results there and returns ``(metrics, info)``: ``metrics`` a flat dict of numbers for the
summary table (SI units, see ``docs/sweeps.md``), ``info`` anything else worth keeping in
``status.json``. A failed run raises; whatever it wrote before failing stays in the directory.

- ``cosim``: a co-simulation through the master's public API (``cosim.config.validate``,
  ``cosim.engine.master.run``, ``cosim.results.write_results``); FMUs come from the per-process
  extraction cache of :func:`cosim.fmi.loader.extracted` (one extraction per worker).
- ``hri``: the monolithic HRI reference simulation (``controllers.monolithic``).
- ``calibration``: laser-tracker measurements simulated from the true robot, a held-out split,
  ``calibration.calibrate``.

Examples
--------
Metrics of recorded samples: a vector variable is reduced to its norm per sample (a 3-4-5
triangle here), a pair to its difference.

>>> import numpy as np
>>> names = ["plant.x[1]", "plant.x[2]", "human.x_d[1]", "human.x_d[2]"]
>>> data = np.array([[0.0, 0.0, 0.0, 0.0], [3.0, 4.0, 3.0, 4.5]])
>>> metric_value(names, data, ["plant.x"], "max")
5.0
>>> metric_value(names, data, ["human.x_d", "plant.x"], "final")
0.5
>>> cosim_sets({"stop_time": 2.0, "ramp.slope": 2.5, "gain.name": "a"})
['ramp.slope=2.5', 'gain.name="a"']
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from cosim.sweep.spec import COSIM_SETTINGS


class RunError(Exception):
    """A run that ran but failed; its partial results are kept, the message says why."""


# ---- metrics from sampled signals -------------------------------------------------------------
def _stat(values: np.ndarray, stat: str) -> float:
    if values.size == 0:
        return float("nan")
    return float(
        {
            "final": lambda v: v[-1],
            "initial": lambda v: v[0],
            "max": np.max,
            "min": np.min,
            "mean": np.mean,
            "rms": lambda v: np.sqrt(np.mean(v**2)),
            "max_abs": lambda v: np.max(np.abs(v)),
        }[stat](values)
    )


def signal(names: list[str], data: np.ndarray, ref: str) -> np.ndarray | None:
    """The samples of one recorded variable or vector.

    Parameters
    ----------
    names : list of str
        The recorded columns, ``instance.variable`` (vector elements ``instance.v[k]``).
    data : numpy.ndarray
        The samples, shape (N, len(names)).
    ref : str
        ``instance.variable``, or a vector's name ``instance.v`` for its elements ``v[1..n]``.

    Returns
    -------
    numpy.ndarray or None
        Shape (N,) for a scalar, (N, n) for a vector (elements in column order); None when
        ``ref`` is not recorded.
    """
    if ref in names:
        return data[:, names.index(ref)]
    cols = [j for j, n in enumerate(names) if n.startswith(ref + "[") and n.endswith("]")]
    return data[:, cols] if cols else None


def metric_value(names: list[str], data: np.ndarray, of: list[str], stat: str) -> float:
    """One metric of recorded samples.

    Parameters
    ----------
    names : list of str
        The recorded columns.
    data : numpy.ndarray
        The samples, shape (N, len(names)).
    of : list of str
        One variable, or two (the metric is taken of ``of[0] - of[1]``, per sample); vectors
        are reduced to their Euclidean norm per sample.
    stat : str
        One of :data:`cosim.sweep.spec.STATS`.

    Returns
    -------
    float
        The statistic in the variables' own unit; NaN when there are no samples.

    Raises
    ------
    RunError
        When a variable of ``of`` was not recorded.
    """
    sig = [signal(names, data, r) for r in of]
    for r, s in zip(of, sig, strict=True):
        if s is None:
            raise RunError(
                f"metric: variable '{r}' was not recorded (add it to "
                "outputs.variables of the config)"
            )
    v = sig[0] if len(sig) == 1 else sig[0] - sig[1]
    if v.ndim == 2:
        v = np.linalg.norm(v, axis=1)
    return _stat(v, stat)


def hri_signal_metrics(get) -> dict[str, float]:
    """The HRI metrics of a run, from whichever of its signals are there.

    Parameters
    ----------
    get : callable
        ``get(name) -> samples (N, 3) or None`` for the names of ``docs/architecture.md``
        (``human.x_d``, ``plant.x``, ``human.f``, ``ioic.M_d``, ``ioic.B_d``, ``ioic.K_d``).

    Returns
    -------
    dict of str to float
        ``tracking_rms`` RMS of ‖x_d − x‖ [m], ``peak_force`` max ‖f‖ [N], and the final
        impedance averaged over the axes, ``M_d`` [kg], ``B_d`` [N·s/m], ``K_d`` [N/m]; a
        metric whose signals are missing is left out.
    """
    out: dict[str, float] = {}
    x_d, x, f = get("human.x_d"), get("plant.x"), get("human.f")
    if x_d is not None and x is not None:
        out["tracking_rms"] = float(np.sqrt(np.mean(np.sum((x_d - x) ** 2, axis=1))))
    if f is not None:
        out["peak_force"] = float(np.max(np.linalg.norm(f, axis=1)))
    for name in ("M_d", "B_d", "K_d"):
        v = get(f"ioic.{name}")
        if v is not None and len(v):
            out[name] = float(np.mean(v[-1]))
    return out


# ---- cosim -------------------------------------------------------------------------------------
def _literal(value: Any) -> str:
    """A TOML literal for a ``--set`` value."""
    import tomli_w

    return tomli_w.dumps({"v": value})[4:].strip()


def cosim_sets(settings: dict[str, Any]) -> list[str]:
    """The ``--set`` overrides of a co-simulation run's settings.

    Parameters
    ----------
    settings : dict
        The run's settings; the keys of :data:`cosim.sweep.spec.COSIM_SETTINGS` (config, stop
        time, step) are not parameters and are left out.

    Returns
    -------
    list of str
        ``instance.variable=value`` with the value as a TOML literal.
    """
    return [f"{k}={_literal(v)}" for k, v in settings.items() if k not in COSIM_SETTINGS]


def load_cosim_system(run: dict[str, Any]):
    """The validated system of a co-simulation run.

    Parameters
    ----------
    run : dict
        The resolved run (:meth:`cosim.sweep.spec.RunSpec.to_dict`).

    Returns
    -------
    cosim.config.validate.System
        The base config with the run's stop time, step and parameters applied.

    Raises
    ------
    cosim.common.problems.ConfigError
        When the config, or a parameter the run sets, does not fit the FMUs.
    """
    from cosim.config.validate import load_and_validate

    s = run["settings"]
    return load_and_validate(
        run["config_path"],
        stop_time=s.get("stop_time"),
        step=s.get("step"),
        sets=cosim_sets(s),
    )


def run_cosim(run: dict[str, Any], out: Path) -> tuple[dict[str, float], dict[str, Any]]:
    """Run one co-simulation and write its results (``results.csv``, ...) into ``out``.

    Parameters
    ----------
    run : dict
        The resolved run.
    out : Path
        An empty directory for the run's files.

    Returns
    -------
    metrics : dict of str to float
        The HRI metrics (:func:`hri_signal_metrics`) of the signals that were recorded, the
        sweep's own metrics, ``sim_wall_time_s`` [s].
    info : dict
        ``fmu_dirs`` (instance -> the extraction directory used), ``macro_steps``.

    Raises
    ------
    RunError
        When the co-simulation stops with an error (results up to it are written) or a
        metric's variable was not recorded.
    cosim.common.problems.ConfigError
        When the run's config does not validate.
    """
    from cosim.engine.master import run as run_master
    from cosim.fmi.loader import extracted
    from cosim.results.files import write_results

    system = load_cosim_system(run)
    fmu_dirs = {r.name: extracted(r.config.fmu) for r in system.instances}
    result = run_master(system)
    write_results(result, system.config, out)
    info = {"fmu_dirs": fmu_dirs, "macro_steps": result.summary.get("macro_steps")}
    if result.error is not None:
        raise RunError(f"co-simulation failed: {result.error}")
    names, data = result.names, result.data
    metrics = hri_signal_metrics(lambda ref: signal(names, data, ref))
    for m in run["metrics"]:
        metrics[m["name"]] = metric_value(names, data, m["of"], m["stat"])
    metrics["sim_wall_time_s"] = float(result.summary.get("wall_time_s", float("nan")))
    return metrics, info


# ---- hri (monolithic reference) ---------------------------------------------------------------
def hri_scenario(s: dict[str, Any]):
    """The default HRI scenario with a sweep run's settings applied.

    Parameters
    ----------
    s : dict
        The run's settings (:data:`cosim.sweep.spec.HRI_SETTINGS`): step and stop time [s],
        the human's ``K_c`` [N/m], ``K_h`` [s], ``K_f`` [-] on every axis, the disturbance's
        amplitude factor, the controller model's mass factor.

    Returns
    -------
    controllers.scenario.Scenario
        :func:`controllers.scenario.default_scenario` with those applied.
    """
    from controllers.ioic import AxisParameters
    from controllers.scenario import Disturbance, default_scenario, perturbed_dynamics

    sc = default_scenario(step=s["step"], stop_time=s["stop_time"])
    axis = AxisParameters(K_h=s["K_h"], K_f=s["K_f"], K_c=s["K_c"])
    d = sc.disturbance
    return replace(
        sc,
        ioic=replace(sc.ioic, axes=tuple(axis for _ in sc.ioic.axes)),
        disturbance=Disturbance(d.amplitude * s["disturbance_scale"], d.omega, d.seed),
        controller_robot=perturbed_dynamics(sc.plant_robot, s["mass_scale"]),
    )


def lqr_gain_error(scenario, learned: np.ndarray | None) -> float:
    """How far the learned impedance gains are from the LQR optimum.

    Parameters
    ----------
    scenario : controllers.scenario.Scenario
        The run's scenario (its IOIC axes give A, B, Q, R).
    learned : numpy.ndarray or None
        The learned gain per axis, or None when nothing was learned.

    Returns
    -------
    float
        The largest relative error ‖K − K*‖ / ‖K*‖ [-] over the axes, K* from python-control;
        NaN when ``learned`` is None.
    """
    from controllers.lqr import learned_gain_report

    if learned is None:
        return float("nan")
    errs = []
    for ax, K in zip(scenario.ioic.axes, learned, strict=True):
        A, B = ax.matrices()
        errs.append(learned_gain_report(A, B, ax.Q, np.array([[ax.R]]), K).relative_error)
    return float(max(errs))


def run_hri(run: dict[str, Any], out: Path) -> tuple[dict[str, float], dict[str, Any]]:
    """Run the monolithic HRI reference simulation and write ``results.npz`` into ``out``.

    Parameters
    ----------
    run : dict
        The resolved run (settings of :data:`cosim.sweep.spec.HRI_SETTINGS`).
    out : Path
        An empty directory for the run's files.

    Returns
    -------
    metrics : dict of str to float
        The HRI metrics (:func:`hri_signal_metrics`), ``lqr_gain_error`` [-],
        ``joint_error_rms`` [rad], ``sim_wall_time_s`` [s].
    info : dict
        ``learned`` (bool), ``learned_gain`` and ``optimal_gain`` (lists).
    """
    from controllers.monolithic import run_monolithic

    s = run["settings"]
    sc = hri_scenario(s)
    r = run_monolithic(sc, s["algorithm"])
    keep = ("human.x_d", "plant.x", "human.f", "ioic.M_d", "ioic.B_d", "ioic.K_d", "ntsm.e")
    np.savez(out / "results.npz", time=r["time"], **{k: r[k] for k in keep})
    metrics = hri_signal_metrics(r.get)
    learned = r["meta"]["learned_gain"]
    metrics["lqr_gain_error"] = lqr_gain_error(sc, learned)
    metrics["joint_error_rms"] = float(np.sqrt(np.mean(r["ntsm.e"] ** 2)))
    metrics["sim_wall_time_s"] = float(r["meta"]["wall_time"])
    info = {
        "learned": learned is not None,
        "learned_gain": None if learned is None else np.asarray(learned).tolist(),
        "optimal_gain": np.asarray(r["meta"]["optimal_gain"]).tolist(),
    }
    return metrics, info


# ---- calibration -------------------------------------------------------------------------------
def run_calibration(run: dict[str, Any], out: Path) -> tuple[dict[str, float], dict[str, Any]]:
    """Simulate laser-tracker measurements, calibrate on a training split, check the rest.

    Writes ``measurements.csv`` and the calibrated robot's TOML into ``out``.

    Parameters
    ----------
    run : dict
        The resolved run (settings of :data:`cosim.sweep.spec.CALIBRATION_SETTINGS`).
    out : Path
        An empty directory for the run's files.

    Returns
    -------
    metrics : dict of str to float
        ``train_rms`` / ``holdout_rms`` (per axis) and ``train_max`` / ``holdout_max``
        (largest position error) [m] after calibration, ``holdout_rms_before`` [m] with the
        nominal robot, counts ``n_identified``, ``n_train``, ``n_holdout`` and
        ``solver_iterations``.
    info : dict
        ``identified`` (the identified parameters' names), ``converged``.
    """
    from calibration.calibrate import calibrate, pose_errors
    from calibration.measurements import write_csv
    from calibration.models import make_model
    from calibration.simulate import tracker_measurements
    from calibration.solvers import LdpsoBtOptions, PsoOptions
    from plant.catalog import load_robot, save_robot

    s = run["settings"]
    true, nominal = load_robot(s["true_robot"]), load_robot(s["robot"])
    rng = np.random.default_rng(s["seed"])
    q = true.random_configurations(s["poses"], rng)
    meas = tracker_measurements(true, q, s["sigma"], rng)
    write_csv(
        meas,
        out / "measurements.csv",
        comment=f"laser tracker simulated from {true.name}, sigma {s['sigma']} m, seed {s['seed']}",
    )
    train, test = meas.split(s["holdout"], rng)
    model = make_model(s["model"], nominal)
    it = s["iterations"]
    result = calibrate(
        model,
        train,
        s["method"],
        seed=s["seed"],
        sigma_position=s["sigma"] if s["sigma"] > 0 else 1e-6,
        pso=PsoOptions(iterations=it) if s["method"] == "pso" else None,
        ldpso=LdpsoBtOptions(iterations=it) if s["method"] == "ldpso-bt" else None,
        max_iterations=it,
    )
    save_robot(result.robot, out / f"{result.robot.name}.toml")
    metrics: dict[str, float] = {
        "n_identified": float(len(result.free)),
        "n_train": float(train.count),
        "n_holdout": float(test.count),
    }
    for label, m in (("train", train), ("holdout", test)):
        if m.count == 0:
            metrics[f"{label}_rms"] = metrics[f"{label}_max"] = float("nan")
            continue
        dp, _ = pose_errors(model, result.x, m)
        metrics[f"{label}_rms"] = float(np.sqrt(np.mean(dp**2)))  # per axis [m]
        metrics[f"{label}_max"] = float(np.max(np.linalg.norm(dp, axis=1)))  # [m]
    if test.count:
        dp0, _ = pose_errors(model, np.zeros_like(result.x), test)
        metrics["holdout_rms_before"] = float(np.sqrt(np.mean(dp0**2)))
    metrics["solver_iterations"] = float(result.solver.iterations)
    info = {"identified": list(result.free), "converged": bool(result.solver.converged)}
    return metrics, info


RUNNERS = {"cosim": run_cosim, "hri": run_hri, "calibration": run_calibration}
