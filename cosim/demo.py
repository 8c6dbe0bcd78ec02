r"""`make demo`: the three papers joined in one experiment, written up under ``out/demo/``.

1. Calibration (the LDPSO-BT paper): simulated laser-tracker measurements of the "true" KR5
   (``kr5_arc_true``, Tab. 2 errors), Levenberg–Marquardt on the DH error model, a calibrated
   robot file (``robocosim simulate-measurements`` and ``robocosim calibrate``).
2. Co-simulation (Liu et al. 2025) of the five FMUs of ``configs/hri_kr5_*.toml``: the plant is
   always the true KR5; the trajectory controller uses the nominal, the calibrated or the true
   kinematics.
   The main run (true kinematics) is ``configs/hri_kr5_native.toml``, all five FMUs native C; the
   same run on the Python FMUs (``configs/hri_kr5.toml``) is compared with it signal by signal.
   The calibrated run is native C too: its trajectory controller is built for the calibrated
   robot (``robocosim build-fmus --robot``, into ``out/demo/fmus/``, the robot compiled in), and
   its config, ``configs/hri_kr5_native.toml`` pointing at that FMU, is written beside it.
3. The true-kinematics run again at 10 ms with every value held and with input derivatives,
   and at 1 ms (``[simulation] input_derivatives``, docs/config.md "Input derivatives").
4. A Markdown report with plots: calibration before/after, Cartesian accuracy of each controller
   model, tracking error, interaction force, learned impedance, the LQR check of the learned
   gain (python-control) and the held-against-derivatives table of 3.

Run with ``python -m cosim.demo --out out/demo`` (after ``make fmus``). Where robocosim is
installed, not cloned: ``robocosim examples DIR``, build the FMUs in ``DIR`` (as that command
says), then ``python -m cosim.demo`` in ``DIR`` (or give ``--configs``). ``--stop-time`` ends the
co-simulations early (a quick look; learning ends at 5 s). Exit 0 when every step worked, 1 when
a run failed (the report still says how far it got), 2 for bad arguments, missing configs or
FMUs.

Examples
--------
The report's kinematic helpers need no FMU. The planar 2R arm of the catalog (links 1.0 m and
0.8 m) has its tool at ``(a1 cos q1 + a2 cos(q1 + q2), a1 sin q1 + a2 sin(q1 + q2), 0)``:

>>> import numpy as np
>>> from cosim.demo import accuracy_table, tool_position
>>> from plant.catalog import load_robot
>>> arm = load_robot("planar2")
>>> np.round(tool_position(arm, np.array([[0.0, 0.0], [0.0, np.pi / 2], [np.pi / 2, 0.0]])), 6)
array([[1.8, 0. , 0. ],
       [1. , 0.8, 0. ],
       [0. , 1.8, 0. ]])

A model compared with itself has no error, the nominal KR5 against the true one some
centimetres at most:

>>> true = load_robot("kr5_arc_true")
>>> print(*accuracy_table({"nominal": load_robot("kr5_arc"), "true": true}, true, 20, 1),
...       sep="\n")
| controller model | RMS error [mm] | max error [mm] |
|---|---|---|
| nominal | ... | ... |
| true | 0.000 | 0.000 |
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant.extras import require_extra

ROOT = Path(__file__).resolve().parents[1]
#: The configs the demo runs by default: the checkout's, else ``./configs`` (an install, after
#: ``robocosim examples .``: the FMUs they name are in ``./build/fmus``).
CONFIGS = ROOT / "configs" if (ROOT / "configs" / "hri_kr5.toml").is_file() else Path("configs")
#: The demo's default output folder, next to ``CONFIGS``.
DEFAULT_OUT = CONFIGS.parent / "out" / "demo"
#: The configs the runs start from: nominal, true (native; the calibrated run's too) and the
#: Python FMUs.
CONFIG_FILES = ("hri_kr5_nominal.toml", "hri_kr5_native.toml", "hri_kr5.toml")
Q0 = np.array([0.0, -1.0, 1.0, 0.0, 1.0, 0.0])  # the scenario's start posture [rad]
LEARNING_END = 5.0  # learning (4 s) and blend (1 s) are over [s]


@dataclass
class Run:
    """One co-simulation of the demo and what the report needs of it.

    Parameters
    ----------
    label : str
        The row's name in the report; its first word names the run's output subfolder.
    config : Path
        The TOML config run.
    robot : str
        The trajectory controller's kinematics: a catalog name or a robot file.
    robot_parameter : str, optional
        The trajectory controller's ``robot`` parameter when it is not ``robot`` (the name of
        the robot compiled into its native FMU).
    result : RunResult, optional
        The run's result, once run.
    out : Path, optional
        Where its results were written, once run.
    model_error : numpy.ndarray, optional
        ``|x_true - fk_model(q)|`` per sample [m], once computed.
    step : float, optional
        The macro step [s] instead of the config's (below 2.5 ms the plant and the human take
        one RK4 substep per step, as at one substep per 2.5 ms).
    input_derivatives : str, optional
        ``"auto"`` or ``"off"`` instead of the config's ``[simulation] input_derivatives``.
    """

    label: str
    config: Path
    robot: str
    robot_parameter: str | None = None
    result: object = None
    out: Path | None = None
    model_error: np.ndarray | None = None  # |x_true - fk_model(q)| per sample [m]
    step: float | None = None
    input_derivatives: str | None = None


def calibrate(out: Path, poses: int, sigma: float, seed: int) -> tuple[Path, Path]:
    """Simulate measurements and calibrate; returns (calibrated robot file, report).

    Runs ``robocosim simulate-measurements`` on the true KR5 and ``robocosim calibrate``
    (DH model, Levenberg-Marquardt, a quarter of the poses held out) into ``out/calibration``.

    Parameters
    ----------
    out : Path
        The demo's output folder.
    poses : int
        Number of measured poses.
    sigma : float
        Laser-tracker noise per axis [m] (standard deviation).
    seed : int
        Random seed of the poses, the noise and the hold-out split.

    Returns
    -------
    robot_file : Path
        The calibrated robot (``kr5_arc_calibrated.toml``).
    report : Path
        The calibration report (``report.md``).

    Raises
    ------
    RuntimeError
        When either command fails.
    """
    from cosim.cli import main as robocosim

    cal = out / "calibration"
    csv = cal / "measurements.csv"
    args = ["simulate-measurements", "--robot", "kr5_arc_true", "--out", str(csv),
            "--poses", str(poses), "--sigma", repr(sigma), "--seed", str(seed)]
    if robocosim(args) != 0:
        raise RuntimeError("simulate-measurements failed")
    args = ["calibrate", "--robot", "kr5_arc", "--model", "dh", "--method", "lm",
            "--measurements", str(csv), "--out", str(cal), "--holdout", "0.25",
            "--seed", str(seed), "--sigma-position", repr(sigma)]
    if robocosim(args) != 0:
        raise RuntimeError("calibrate failed")
    return cal / "kr5_arc_calibrated.toml", cal / "report.md"


def native_config_for(robot_file: Path, out: Path, configs: Path = CONFIGS) -> tuple[Path, str]:
    """Build the native trajectory controller of a robot file and a config that uses it.

    The FMU goes to ``out/fmus/`` (:func:`fmus.robot_fmus.build_robot_fmus`); the config is
    ``configs/hri_kr5_native.toml`` with every FMU path made absolute and the trajectory
    controller's replaced by that FMU, written as ``out/hri_kr5_calibrated_native.toml``.

    Parameters
    ----------
    robot_file : Path
        The robot (``.toml``).
    out : Path
        The demo's output folder.
    configs : Path, optional
        The folder of ``hri_kr5_native.toml`` (default :data:`CONFIGS`).

    Returns
    -------
    config : Path
        The config written.
    name : str
        The robot's name: the value of the controller's ``robot`` parameter.

    Raises
    ------
    fmus.native.build.BuildError
        When the FMU does not compile.
    """
    import tomllib

    import tomli_w

    from fmus.robot_fmus import build_robot_fmus, load_robot_file

    robot = load_robot_file(robot_file)
    [(fmu, _)] = build_robot_fmus(robot, out / "fmus", ("native",), ["TrajectoryController"])
    source = configs / "hri_kr5_native.toml"
    data = tomllib.loads(source.read_text())
    for instance in data["instances"].values():
        instance["fmu"] = str((source.parent / instance["fmu"]).resolve())
    data["instances"]["ntsm"]["fmu"] = str(fmu.resolve())
    data["instances"]["ntsm"].setdefault("parameters", {})["robot"] = robot.name
    config = out / "hri_kr5_calibrated_native.toml"
    config.write_text(
        f"# {source.name} with the trajectory controller built for {robot_file.name}"
        " (written by the demo)\n" + tomli_w.dumps(data)
    )
    return config, robot.name


def tool_position(robot, q: np.ndarray) -> np.ndarray:
    """Tool positions [m] of ``robot`` at the joint angles ``q`` (rows).

    Parameters
    ----------
    robot : Robot
        The robot model (:func:`plant.catalog.load_robot`).
    q : numpy.ndarray
        Joint angles [rad], shape (m, n): one configuration per row.

    Returns
    -------
    positions : numpy.ndarray
        Tool positions in the base frame [m], shape (m, 3).
    """
    from plant.kinematics import position_function

    fk = position_function(robot.n).map(q.shape[0])
    return np.asarray(fk(q.T, robot.kinematic_parameters())).T


def accuracy_table(robots: dict[str, object], true_robot, count: int, seed: int) -> list[str]:
    """Position error of each model against the true robot on random poses in the ranges.

    Parameters
    ----------
    robots : dict of str to Robot
        The models compared, by row label.
    true_robot : Robot
        The reference; the poses are drawn inside its joint ranges (10 % margin).
    count : int
        Number of random poses.
    seed : int
        Seed of the poses (``numpy.random.default_rng``).

    Returns
    -------
    lines : list of str
        A Markdown table: per model the RMS and the largest tool-position error [mm].
    """
    q = true_robot.random_configurations(count, np.random.default_rng(seed), margin=0.1)
    truth = tool_position(true_robot, q)
    lines = ["| controller model | RMS error [mm] | max error [mm] |", "|---|---|---|"]
    for label, robot in robots.items():
        err = np.linalg.norm(tool_position(robot, q) - truth, axis=1) * 1e3
        lines.append(f"| {label} | {np.sqrt(np.mean(err**2)):.3f} | {err.max():.3f} |")
    return lines


def co_simulate(run: Run, out: Path, stop_time: float | None = None) -> None:
    """Run one config through the master (x0 of the IOIC = the controller model's belief).

    Sets ``run.result`` and ``run.out`` and writes the results there; prints the wall time
    and the status.

    Parameters
    ----------
    run : Run
        The run; the trajectory controller gets ``run.robot`` as its kinematics.
    out : Path
        The demo's output folder.
    stop_time : float, optional
        Stop time [s] instead of the config's (default None: the config's 12 s).

    Raises
    ------
    ConfigError
        When the config does not validate.
    """
    from cosim.config.validate import load_and_validate
    from cosim.engine.master import run as run_system
    from cosim.results.files import write_results
    from plant.catalog import load_robot

    x0 = tool_position(load_robot(run.robot), Q0[None, :])[0]
    sets = [f'ntsm.robot="{run.robot_parameter or run.robot}"', f"ioic.x0={x0.tolist()}"]
    if run.step is not None and run.step < 0.0025:
        sets += ["plant.substeps=1", "human.substeps=1"]
    system = load_and_validate(run.config, sets=sets, stop_time=stop_time, step=run.step)
    if run.input_derivatives is not None:
        system.config.simulation.input_derivatives = run.input_derivatives
    t0 = time.perf_counter()
    run.result = run_system(system)
    run.out = out / run.label.split()[0]
    write_results(run.result, system.config, run.out)
    status = "ok" if run.result.ok else f"FAILED: {run.result.error}"
    print(f"demo: {run.label}: {time.perf_counter() - t0:.1f} s wall, {status}")


def vector(result, name: str, size: int) -> np.ndarray:
    """The columns ``name[1]..name[size]`` of a result as one array.

    Parameters
    ----------
    result : RunResult
        A run's result.
    name : str
        The vector's name, ``"instance.variable"``.
    size : int
        Its number of elements.

    Returns
    -------
    values : numpy.ndarray
        Shape (samples, size), in the variable's unit.
    """
    return np.stack([result.column(f"{name}[{i + 1}]") for i in range(size)], axis=1)


def hri_rows(runs: list[Run]) -> list[str]:
    """The interaction table: model error, task error and force after learning, joint error.

    Parameters
    ----------
    runs : list of Run
        The finished runs (with ``model_error``).

    Returns
    -------
    lines : list of str
        A Markdown table, one row per run: model error RMS [mm], task error RMS after
        learning [mm], peak force [N], RMS force after learning [N], largest joint error
        [mrad].
    """
    lines = [
        "| controller kinematics | model error RMS [mm] | task error RMS after learning [mm] "
        "| peak force [N] | RMS force after learning [N] | joint error max [mrad] |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs:
        res = r.result
        late = res.times >= LEARNING_END
        task = np.linalg.norm(vector(res, "human.x_d", 3) - vector(res, "plant.x", 3), axis=1)
        force = np.linalg.norm(vector(res, "human.f", 3), axis=1)
        joint = np.abs(vector(res, "ntsm.e", 6)).max()
        if late.any():
            task_late = f"{np.sqrt(np.mean(task[late] ** 2)) * 1e3:.3f}"
            force_late = f"{np.sqrt(np.mean(force[late] ** 2)):.3f}"
        else:  # a run stopped before learning ended (--stop-time)
            task_late = force_late = f"(ends before {LEARNING_END:g} s)"
        lines.append(
            f"| {r.label} | {np.sqrt(np.mean(r.model_error**2)) * 1e3:.3f} "
            f"| {task_late} | {force.max():.2f} | {force_late} | {joint * 1e3:.2f} |"
        )
    return lines


def gain_rows(runs: list[Run]) -> list[str]:
    """Learned impedance per axis and the LQR check of the learned gain (python-control).

    Parameters
    ----------
    runs : list of Run
        The finished runs.

    Returns
    -------
    lines : list of str
        A Markdown table, one row per run and axis: the learned M_d [kg], B_d [N s/m],
        K_d [N/m] at the end, the optimal ones, the gain's relative error against the LQR
        gain and against the learning loop's reference at the 10 ms step, the cost ratio and
        whether the closed loop is stable.
    """
    from controllers.ioic import IoicParameters, gain_from_impedance
    from controllers.lqr import learned_gain_report

    axes = IoicParameters.default(3).axes
    lines = [
        "| controller kinematics | axis | M_d [kg] | B_d [N s/m] | K_d [N/m] "
        "| optimal M_d / B_d / K_d | gain error vs LQR | gain error vs the loop's reference "
        "| cost ratio | closed loop stable |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        res = r.result
        for i, ax in enumerate(axes):
            M, B, K = (res.column(f"ioic.{n}[{i + 1}]")[-1] for n in ("M_d", "B_d", "K_d"))
            A_, B_ = ax.matrices()
            report = learned_gain_report(A_, B_, ax.Q, np.array([[ax.R]]),
                                         gain_from_impedance(M, B, K))
            K_opt = ax.optimal_gain()
            opt = f"{1 / K_opt[2]:.3f} / {K_opt[1] / K_opt[2]:.2f} / {K_opt[0] / K_opt[2]:.1f}"
            # what the learner converges to at the 10 ms step (docs/hri_scenario.md)
            K_loop = ax.references(0.01)["data"]
            loop = np.linalg.norm(gain_from_impedance(M, B, K) - K_loop) / np.linalg.norm(K_loop)
            lines.append(
                f"| {r.label} | {'xyz'[i]} | {M:.3f} | {B:.2f} | {K:.1f} | {opt} "
                f"| {report.relative_error:.2%} | {loop:.2%} | {report.cost_ratio:.4f} "
                f"| {report.stable} |"
            )
    return lines


def late_rms(result, name: str) -> float:
    """RMS over the run after learning (``t >= LEARNING_END``) of the norm of a 3-vector.

    Parameters
    ----------
    result : RunResult
        A run's result.
    name : str
        ``"instance.variable"`` of a vector of 3, or ``"task"`` for ``human.x_d - plant.x``.

    Returns
    -------
    float
        The RMS, in the signal's unit (NaN when the run ends before learning does).
    """
    late = result.times >= LEARNING_END
    if name == "task":
        value = vector(result, "human.x_d", 3) - vector(result, "plant.x", 3)
    else:
        value = vector(result, name, 3)
    if not late.any():
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(value[late] ** 2, axis=1))))


def coupling_rows(runs: list[Run]) -> list[str]:
    """Held values against input derivatives: the same run at 10 ms both ways and at 1 ms.

    Parameters
    ----------
    runs : list of Run
        The finished runs; the last one is the reference (the finest step).

    Returns
    -------
    lines : list of str
        A Markdown table, one row per run: the learned gain's largest relative error over the
        axes against python-control's continuous K*, the axes that kept K0, the task error
        and force RMS after learning and the learned impedance of axis x, each with its
        relative difference from the reference run.
    """
    from controllers.ioic import IoicParameters, gain_from_impedance

    axes = IoicParameters.default(3).axes
    ref = runs[-1].result

    def impedance(res) -> np.ndarray:
        return np.array([[res.column(f"ioic.{n}[{i + 1}]")[-1] for n in ("M_d", "B_d", "K_d")]
                         for i in range(len(axes))])

    def versus(value: float, reference: float) -> str:
        return "" if value is reference else f" ({value / reference - 1:+.2%})"

    ref_task, ref_force, ref_imp = late_rms(ref, "task"), late_rms(ref, "human.f"), impedance(ref)
    lines = [
        "| run | gain error vs K*, worst axis | axes that kept K0 | task error RMS after "
        "learning [mm] | force RMS after learning [N] | M_d / B_d / K_d (x) "
        "| impedance, largest difference over the axes |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in runs:
        res = r.result
        imp = impedance(res)
        errors = []
        for ax, (M, B, K) in zip(axes, imp, strict=True):
            K_opt = ax.optimal_gain()
            gain = gain_from_impedance(M, B, K)
            errors.append(np.linalg.norm(gain - K_opt) / np.linalg.norm(K_opt))
        fell = [a for i, a in enumerate("xyz") if res.column(f"ioic.fallback[{i + 1}]")[-1]]
        task, force = late_rms(res, "task"), late_rms(res, "human.f")
        diff = "" if res is ref else f"{np.max(np.abs(imp / ref_imp - 1)):.2%}"
        lines.append(
            f"| {r.label} | {max(errors):.3%} | {', '.join(fell) or 'none'} "
            f"| {task * 1e3:.4f}{'' if res is ref else versus(task, ref_task)} "
            f"| {force:.4f}{'' if res is ref else versus(force, ref_force)} "
            f"| {imp[0, 0]:.3f} / {imp[0, 1]:.2f} / {imp[0, 2]:.1f} | {diff or '(reference)'} |"
        )
    return lines


def plots(runs: list[Run], out: Path) -> list[str]:
    """The report's PNGs: tracking error, interaction force, joint error, learned impedance.

    Parameters
    ----------
    runs : list of Run
        The finished runs, one curve each.
    out : Path
        The folder the PNGs are written into.

    Returns
    -------
    links : list of str
        The Markdown image links, in the report's order.
    """
    require_extra("plots", "matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    panels = (
        ("tracking_error.png", "Task tracking error |x_d - x|", "mm",
         lambda res: np.linalg.norm(vector(res, "human.x_d", 3) - vector(res, "plant.x", 3),
                                    axis=1) * 1e3),
        ("interaction_force.png", "Interaction force |f|", "N",
         lambda res: np.linalg.norm(vector(res, "human.f", 3), axis=1)),
        ("joint_error.png", "Joint tracking error max_i |e_i|", "mrad",
         lambda res: np.abs(vector(res, "ntsm.e", 6)).max(axis=1) * 1e3),
    )
    for file, title, unit, signal in panels:
        fig, ax = plt.subplots(figsize=(8, 3.5))
        for r in runs:
            ax.plot(r.result.times, signal(r.result), label=r.label, lw=1)
        ax.axvspan(0, 4.0, color="0.92", label="learning window")
        ax.set(title=title, xlabel="time [s]", ylabel=unit)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / file, dpi=110)
        plt.close(fig)
        figures.append(f"![{title}]({file})")
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.2))
    for ax, name, unit in zip(axs, ("M_d", "B_d", "K_d"), ("kg", "N s/m", "N/m"), strict=True):
        for r in runs:
            ax.plot(r.result.times, r.result.column(f"ioic.{name}[1]"),
                    label=r.label, lw=1)
        ax.set(title=f"{name} (x axis)", xlabel="time [s]", ylabel=unit)
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "impedance.png", dpi=110)
    plt.close(fig)
    figures.append("![Learned impedance](impedance.png)")
    return figures


def native_rows(native: Run, python: Run) -> list[str]:
    """Largest difference per recorded signal between the native and the Python FMU run.

    Parameters
    ----------
    native : Run
        The run on the native C FMUs.
    python : Run
        The same run on the Python FMUs.

    Returns
    -------
    lines : list of str
        Both real-time factors and a Markdown table (largest absolute difference and largest
        absolute value per signal), or one line saying why they were not compared.
    """
    a, b = native.result, python.result
    if a is None or b is None or not (a.ok and b.ok) or a.names != b.names:
        return ["(not compared: a run failed or the recorded signals differ)"]
    rtf = [r.summary.get("real_time_factor", float("nan")) for r in (a, b)]
    lines = [
        f"Real-time factor: native {rtf[0]:.1f}, Python FMUs {rtf[1]:.1f}.",
        "",
        "| signal | max abs difference | max abs value |",
        "|---|---|---|",
    ]
    for j, name in enumerate(b.names):
        diff = float(np.max(np.abs(a.data[:, j] - b.data[:, j])))
        lines.append(f"| {name} | {diff:.3g} | {float(np.max(np.abs(b.data[:, j]))):.4g} |")
    return lines


def write_report(out: Path, cal_report: Path, accuracy: list[str], runs: list[Run],
                 wall: float, python: Run | None = None,
                 coupling: list[Run] | None = None) -> Path:  # fmt: skip
    """Write ``out/report.md``: calibration, accuracy, interaction, LQR check, native vs Python.

    Parameters
    ----------
    out : Path
        The demo's output folder.
    cal_report : Path
        The calibration report (linked, relative to ``out``).
    accuracy : list of str
        The accuracy table (:func:`accuracy_table`).
    runs : list of Run
        The nominal, calibrated and true-kinematics runs (the last one native C).
    wall : float
        The demo's wall time so far [s].
    python : Run, optional
        The true-kinematics run on the Python FMUs, compared with the last of ``runs``.
    coupling : list of Run, optional
        The true-kinematics run at 10 ms with values held, with input derivatives, and at
        1 ms (:func:`coupling_rows`).

    Returns
    -------
    path : Path
        The report written.
    """
    done = [r for r in runs if r.result is not None and r.result.ok]
    lines = [
        "# robocosim demo: calibration feeding human–robot interaction control",
        "",
        "The plant is the true KUKA KR5 arc (`kr5_arc_true`: the LDPSO-BT paper's Tab. 1 + Tab. 2 "
        "errors). "
        "A human (K_h = 0.2 s, K_f = 1, K_c = 500 N/m per axis) guides the end effector along a "
        "5 cm figure eight; the impedance controller learns its gain by data-driven policy "
        "iteration during the first 4 s and blends it in over 1 s; the trajectory controller "
        "(IK + NTSM, masses 10 % off) uses the kinematics named in each row. Five FMUs, "
        "10 ms Jacobi co-simulation, 12 s.",
        "",
        "## 1. Calibration (the LDPSO-BT paper)",
        "",
        f"Full report: [{cal_report.relative_to(out)}]({cal_report.relative_to(out)}).",
        "",
        "Cartesian accuracy of each controller model on 500 random poses inside the joint "
        "ranges (independent of the calibration's own poses):",
        "",
        *accuracy,
        "",
        "![held-out errors before/after](calibration/errors.png)",
        "",
        "## 2. Human–robot interaction (Liu et al. 2025)",
        "",
        "Model error is |x_true − fk_model(q)| along each run (what calibration buys); task error "
        "is |x_d − x|, the human's intent minus the true tool position. The impedance controller "
        "closes its loop on the measured tool position (`plant.x`) and the human closes the "
        "task loop, so an absolute model error reaches the task only through the IK's Jacobian "
        "and the joint reference; compare the rows rather than expecting the model error to "
        "appear one to one.",
        "",
        *(hri_rows(done) if done else ["(no run finished)"]),
        "",
        "### Learned impedance and the LQR check",
        "",
        "Learned gain K = [K_d, B_d, 1] / M_d against python-control's `lqr` on the nominal "
        "outer-loop model (A, B from the human model, Q = diag(100, 1, 0.1), R = 0.1).",
        "",
        *(gain_rows(done) if done else []),
        "",
        *(plots(done, out) if done else []),
        "",
        "### Native C FMUs against the Python FMUs",
        "",
        "The true-kinematics run is all native C FMUs (`configs/hri_kr5_native.toml`); the same "
        "run on the Python FMUs (`configs/hri_kr5.toml`). The learning window agrees bit for "
        "bit; from the policy iteration on, the native IOIC's QR least squares rounds "
        "differently from numpy's SVD.",
        "",
        *(native_rows(runs[-1], python) if python is not None else ["(not run)"]),
        "",
        "### Values held or with their derivatives",
        "",
        "The true-kinematics run (all native) with `[simulation] input_derivatives` \"off\" "
        "(every value held over the 10 ms step) and \"auto\" (the plant's tool position "
        "travels to the human with its velocity, so the human perceives the error of each "
        "instant instead of h/2 late, and so on wherever both FMUs allow), and at a 1 ms step, "
        "the reference of the last columns (same components and parameters).",
        "",
        *(coupling_rows(coupling) if coupling and all(r.result is not None and r.result.ok
                                                      for r in coupling)
          else ["(not run, or a run failed)"]),
        "",
        "## Runs",
        "",
    ]
    for r in [*runs, *([python] if python is not None else []), *(coupling or [])]:
        status = "not run" if r.result is None else ("ok" if r.result.ok else
                                                     f"FAILED: {r.result.error}")
        rtf = "" if r.result is None else \
            f", real-time factor {r.result.summary.get('real_time_factor', float('nan')):.1f}"
        shown = r.config.relative_to(out) if r.config.is_relative_to(out) else \
            Path(r.config.parent.name, r.config.name)
        lines.append(f"- {r.label}: `{shown}`, results in "
                     f"`{r.out.relative_to(out) if r.out else '-'}`: {status}{rtf}")
    lines += ["", f"Demo wall time: {wall:.0f} s."]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m cosim.demo``: calibrate, co-simulate the runs, write the report.

    Parameters
    ----------
    argv : list of str, optional
        ``--out DIR``, ``--configs DIR``, ``--stop-time T`` [s], ``--poses N``, ``--sigma S``
        [m], ``--seed K``; None reads ``sys.argv``.

    Returns
    -------
    code : int
        0 when every step worked, 1 when the calibration or a run failed, 2 when a config or
        an FMU it names is missing (bad arguments exit with 2 through argparse).
    """
    parser = argparse.ArgumentParser(prog="python -m cosim.demo",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument("--configs", type=Path, default=CONFIGS,
                        help=f"folder of the configs {', '.join(CONFIG_FILES)}")
    parser.add_argument("--stop-time", type=float, default=None,
                        help="stop the co-simulations at this time [s] (default: the configs' "
                        f"12 s; learning ends at {LEARNING_END:g} s)")
    parser.add_argument("--poses", type=int, default=60, help="calibration poses")
    parser.add_argument("--sigma", type=float, default=2e-5, help="tracker noise per axis [m]")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    from cosim.common.problems import ConfigError
    from plant.catalog import load_robot

    missing = [n for n in CONFIG_FILES if not (args.configs / n).is_file()]
    if missing:
        print(f"demo: no {args.configs / missing[0]}: write the example configs with "
              "`robocosim examples DIR` and run the demo in DIR, or give --configs",
              file=sys.stderr)
        return 2
    configs = args.configs.resolve()

    wall = time.perf_counter()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    try:
        robot_file, cal_report = calibrate(out, args.poses, args.sigma, args.seed)
    except (RuntimeError, ValueError) as exc:
        print(f"demo: calibration failed: {exc}", file=sys.stderr)
        return 1
    try:
        calibrated_config, calibrated_name = native_config_for(robot_file, out, configs)
    except Exception as exc:  # a compiler error: the message says which file and command
        print(f"demo: building the calibrated robot's FMUs failed: {exc}", file=sys.stderr)
        return 1
    true_robot = load_robot("kr5_arc_true")
    models = {"nominal": load_robot("kr5_arc"), "calibrated": load_robot(robot_file),
              "true": true_robot}
    accuracy = accuracy_table(models, true_robot, 500, args.seed + 1)
    nominal, native, python_fmus = (configs / n for n in CONFIG_FILES)
    runs = [
        Run("nominal (Tab. 1)", nominal, "kr5_arc"),
        Run("calibrated (LM, DH)", calibrated_config, str(robot_file), calibrated_name),
        Run("true (perfect calibration)", native, "kr5_arc_true"),
    ]
    python = Run("pythonfmu (true kinematics, Python FMUs)", python_fmus, "kr5_arc_true")
    failed = False
    try:
        for run, model in zip(runs, models.values(), strict=True):
            co_simulate(run, out, args.stop_time)
            q = vector(run.result, "plant.q", 6)
            run.model_error = np.linalg.norm(
                tool_position(model, q) - vector(run.result, "plant.x", 3), axis=1)
            failed |= not run.result.ok
        co_simulate(python, out, args.stop_time)
        coupling = [
            Run("held-10ms (values held, 10 ms)", native, "kr5_arc_true", input_derivatives="off"),
            Run("derivatives-10ms (input derivatives, 10 ms)", native, "kr5_arc_true",
                input_derivatives="auto"),
            Run("derivatives-1ms (input derivatives, 1 ms)", native, "kr5_arc_true", step=0.001,
                input_derivatives="auto"),
        ]
        for run in coupling:
            co_simulate(run, out, args.stop_time)
            failed |= not run.result.ok
    except ConfigError as exc:  # e.g. FMUs not built
        print(f"demo: {exc}\n(build the FMUs the configs name: `robocosim build-fmus` in the "
              "configs' parent folder)", file=sys.stderr)
        return 2
    failed |= not python.result.ok
    report = write_report(out, cal_report, accuracy, runs, time.perf_counter() - wall, python,
                          coupling)
    print(f"demo: report in {report}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
