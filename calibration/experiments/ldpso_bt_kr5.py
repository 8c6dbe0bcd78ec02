"""Reproduction of the LDPSO-BT paper: KUKA KR5 arc, Tab. 2 errors, PSO vs LDPSO-BT vs LM vs IPOPT.

Setup (documented choices; the paper's pose sets and noise are not given): the true robot is
``kr5_arc_true`` (Tab. 1 + Tab. 2), 50 training poses uniform within the joint limits, measured
by a laser tracker with sigma = 0.01 mm per axis on the flange centre, base known; 30 test poses,
errors against the true flange positions. Standard DH error model, 19 identifiable parameters.
Swarm search box: +-1 mm, +-0.05 rad around the nominal. Swarms run with several seeds.

Run: ``python -m calibration.experiments.ldpso_bt_kr5 [--out out/ldpso_bt_kr5] [--seeds 5]``.
Writes ``report.md`` and PNGs (Figs. 2–4 style X/Y/Z errors per method, convergence).

Examples
--------
The pose-selection part at a small size (the full run takes minutes):

>>> import numpy as np
>>> from calibration.measurements import Measurements
>>> from calibration.simulate import true_poses
>>> nominal, true = load_robot("kr5_arc"), load_robot("kr5_arc_true")
>>> rng = np.random.default_rng(0)
>>> q = nominal.random_configurations(5, rng)
>>> test = Measurements.from_poses(q, true_poses(true, q), orientation=False)
>>> print(pose_selection(make_model("dh", nominal), nominal, true, test, rng,
...                      count=10, candidates=25, repeats=1))
10 poses chosen greedily (D-optimal) from 25 random candidates vs 10 random poses, LM, 1 noise
draws / random sets: test RMS ... mm vs ... mm.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from calibration.calibrate import calibrate, pose_errors, select_poses
from calibration.experiments.command import ExperimentCommand, write_report
from calibration.measurements import Measurements
from calibration.models import make_model
from calibration.report import error_stats, plot_convergence, plot_xyz_errors
from calibration.simulate import tracker_measurements, true_poses
from calibration.solvers import LdpsoBtOptions, PsoOptions
from plant.catalog import load_robot

SIGMA = 1e-5
PAPER = {"pso": (164.91, 0.14, 0.13, 0.10), "ldpso-bt": (95.90, 0.18, 0.18, 0.15)}


def _less(a: float, b: float) -> str:
    """``a`` relative to ``b`` in words: "37 % less" or "12 % more"."""
    p = 100.0 * (1.0 - a / b)
    return f"{abs(p):.0f} % {'less' if p >= 0 else 'more'}"


def pose_selection(
    model, nominal, true, test, rng, count: int = 20, candidates: int = 300, repeats: int = 10
) -> str:
    """Greedy D-optimal ``count`` of ``candidates`` random poses vs ``count`` random poses (LM).

    Parameters
    ----------
    model : calibration.models.ErrorModel
        The error model.
    nominal : plant.robot.Robot
        The nominal robot (candidate poses within its limits).
    true : plant.robot.Robot
        The true robot measured (tracker noise :data:`SIGMA` [m] per axis).
    test : calibration.measurements.Measurements
        Test poses with the true flange positions.
    rng : numpy.random.Generator
        Source of the candidates, the noise of the candidates and the random sets.
    count : int, optional
        Poses per calibration (default 20).
    candidates : int, optional
        Random candidate poses (default 300).
    repeats : int, optional
        Noise draws of the D-optimal set and random sets compared (default 10).

    Returns
    -------
    str
        One sentence with the mean test RMS [mm] of both choices.
    """
    q_cand = nominal.random_configurations(candidates, rng)
    cand = tracker_measurements(true, q_cand, SIGMA, rng)
    chosen = select_poses(model, cand, count)
    rms = {}
    for label, sets in (
        ("D-optimal", [chosen] * repeats),
        ("random", [rng.choice(candidates, count, replace=False) for _ in range(repeats)]),
    ):
        vals = []
        for k, idx in enumerate(sets):
            noisy = tracker_measurements(true, q_cand[idx], SIGMA, np.random.default_rng(100 + k))
            res = calibrate(model, noisy, "lm")
            dp, _ = pose_errors(model, res.x, test)
            vals.append(error_stats(dp, None)["rms"])
        rms[label] = float(np.mean(vals))
    return (
        f"{count} poses chosen greedily (D-optimal) from {candidates} random candidates vs "
        f"{count} random poses, LM, {repeats} noise draws / random sets: test RMS "
        f"{rms['D-optimal'] * 1e3:.4f} mm vs {rms['random'] * 1e3:.4f} mm."
    )


def run(out: Path, seeds: int = 5, n_train: int = 50, n_test: int = 30) -> Path:
    """Run the experiment and write the report into ``out``.

    Parameters
    ----------
    out : pathlib.Path
        Output folder (created): ``report.md``, ``errors_<method>.png``, ``convergence.png``.
    seeds : int, optional
        Seeds of each swarm solver (default 5).
    n_train : int, optional
        Training poses (default 50).
    n_test : int, optional
        Test poses (default 30).

    Returns
    -------
    pathlib.Path
        The ``report.md`` written.
    """
    out.mkdir(parents=True, exist_ok=True)
    nominal, true = load_robot("kr5_arc"), load_robot("kr5_arc_true")
    rng = np.random.default_rng(0)
    q_train = nominal.random_configurations(n_train, rng)
    train = tracker_measurements(true, q_train, SIGMA, rng)
    q_test = nominal.random_configurations(n_test, rng)
    test = Measurements.from_poses(q_test, true_poses(true, q_test), orientation=False)
    model = make_model("dh", nominal)
    t0 = time.perf_counter()
    ref = calibrate(model, tracker_measurements(true, q_train, 0.0, rng), "lm")
    build = time.perf_counter() - t0
    rows, histories, results, over_seeds = [], {}, {}, {}
    for method in ("lm", "ipopt", "pso", "ldpso-bt"):
        runs = []
        for seed in range(seeds if method in ("pso", "ldpso-bt") else 1):
            res = calibrate(
                model, train, method, seed=seed, pso=PsoOptions(), ldpso=LdpsoBtOptions()
            )
            dp, _ = pose_errors(model, res.x, test)
            runs.append((res, error_stats(dp, None), dp))
        res, st, dp = runs[0]
        results[method] = (res, dp)
        histories[method] = res.solver.history_cost
        dx = res.x - ref.x
        is_rad = np.array([u == "rad" for u in model.units])
        maxs = [r[1]["max"] for r in runs]
        times = [r[0].solver.seconds for r in runs]
        over_seeds[method] = (float(np.mean(times)), float(np.mean(maxs)))
        rows.append(
            f"| {method} | {res.solver.seconds:.4f} | {res.solver.iterations} | "
            f"{res.solver.evaluations} | {st['rms'] * 1e3:.4f} | {st['max'] * 1e3:.4f} | "
            f"{st['max_x'] * 1e3:.3f} / {st['max_y'] * 1e3:.3f} / {st['max_z'] * 1e3:.3f} | "
            f"{np.abs(dx[~is_rad]).max() * 1e3:.4f} | {np.abs(dx[is_rad]).max() * 1e3:.4f} | "
            f"{np.mean(times):.3f} ± {np.std(times):.3f} | "
            f"{np.mean(maxs) * 1e3:.4f} [{np.min(maxs) * 1e3:.4f}, {np.max(maxs) * 1e3:.4f}] |"
        )
    dp0, _ = pose_errors(model, np.zeros(model.nx), test)
    before = error_stats(dp0, None)
    selection = pose_selection(model, nominal, true, test, rng)
    for method, (_res, dp) in results.items():
        plot_xyz_errors(
            dp0, dp, out / f"errors_{method}.png",
            f"the LDPSO-BT paper, KR5 arc: 30 test poses, {method}",
        )
    plot_convergence(
        histories, out / "convergence.png",
        "the LDPSO-BT paper: training cost per iteration (seed 0 runs)",
    )
    pso, ldp = results["pso"][0], results["ldpso-bt"][0]
    better = over_seeds["ldpso-bt"][1] < over_seeds["pso"][1]
    verdict = (
        "beats PSO in accuracy here"
        if better
        else "does not beat PSO in accuracy here; it is only faster, by spending fewer evaluations"
    )
    lines = [
        "# Reproduction of the LDPSO-BT paper: KR5 arc, Tab. 2 errors",
        "",
        f"Training: {n_train} random poses, laser tracker sigma = {SIGMA * 1e3} mm per axis, "
        f"flange centre, base known. Test: {n_test} random poses, errors against the true flange "
        "positions. Standard DH model.",
        f"Reference for the parameter error: LM on the same poses without noise "
        f"(set-up incl. build {build:.2f} s).",
        "",
        "## Identifiability",
        "",
        results["lm"][0].identifiability.summary(),
        "",
        "## Errors before calibration (30 test poses)",
        "",
        f"max |X|, |Y|, |Z| = {before['max_x'] * 1e3:.1f}, {before['max_y'] * 1e3:.1f}, "
        f"{before['max_z'] * 1e3:.1f} mm (paper: 47.1, 51.8, 52.8 mm); "
        f"RMS {before['rms'] * 1e3:.1f} mm.",
        "",
        "## Solvers",
        "",
        "Wall time is the solve only (model build apart), on a shared 2-core machine (other jobs "
        "running: times are noisy). Seed-0 run in the first columns; the "
        f"last two columns over {seeds} seeds for the swarms (mean ± sd time; mean [min, max] "
        "of the test max error).",
        "",
        "| method | time [s] | iterations | cost evaluations | test RMS [mm] | test max [mm] | "
        "max abs X / Y / Z [mm] | param err length [mm] | param err angle [mrad] | "
        "time over seeds [s] | test max over seeds [mm] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"Paper (Tab. 3 and Figs. 2–4): PSO {PAPER['pso'][0]} s, max X/Y/Z after "
        f"{PAPER['pso'][1]}/{PAPER['pso'][2]}/{PAPER['pso'][3]} mm; "
        f"LDPSO-BT {PAPER['ldpso-bt'][0]} s, "
        f"{PAPER['ldpso-bt'][1]}/{PAPER['ldpso-bt'][2]}/{PAPER['ldpso-bt'][3]} mm.",
        "",
        "## Does LDPSO-BT beat PSO?",
        "",
        f"At the default budgets (PSO 60 particles x 500 iterations = {pso.solver.evaluations} "
        f"evaluations; LDPSO-BT 4x25 -> 1x10 particles x 500 iterations = "
        f"{ldp.solver.evaluations} evaluations, "
        f"{100 * (1 - ldp.solver.evaluations / pso.solver.evaluations):.0f} % fewer) LDPSO-BT "
        f"takes {_less(ldp.solver.seconds, pso.solver.seconds)} time than PSO in the seed-0 run "
        f"(paper: 41.85 % less), because its population shrinks. Over {seeds} seeds: mean time "
        f"{over_seeds['ldpso-bt'][0]:.2f} s vs {over_seeds['pso'][0]:.2f} s "
        f"({_less(over_seeds['ldpso-bt'][0], over_seeds['pso'][0])}), mean test "
        f"max error {over_seeds['ldpso-bt'][1] * 1e3:.3f} mm vs {over_seeds['pso'][1] * 1e3:.3f} "
        f"mm. So LDPSO-BT {verdict}. The equal-budget comparison is in "
        "`bench/bench_calibration.py`. LM reaches the noise floor in milliseconds, about "
        f"{over_seeds['pso'][0] / results['lm'][0].solver.seconds:.0f} times faster than PSO.",
        "",
        "## Pose selection (optional tool)",
        "",
        selection,
        "",
        "![convergence](convergence.png)",
        "",
        *[f"![{m}](errors_{m}.png)" for m in results],
        "",
    ]
    return write_report(out, lines)


#: ``python -m calibration.experiments.ldpso_bt_kr5 [--out DIR] [--seeds N]``: runs, prints the
#: report.
main = ExperimentCommand(run, __doc__, "out/ldpso_bt_kr5", {"seeds": 5})


if __name__ == "__main__":
    raise SystemExit(main())
