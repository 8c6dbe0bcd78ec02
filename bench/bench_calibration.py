"""Calibration benchmark (prints figures; not a test). Cases:

1. The KR5 case of the LDPSO-BT paper (kr5_arc_true, Tab. 2 errors), 50 poses, laser tracker
   sigma = 0.01 mm: LM held-out RMS against the noise floor (1.10: 10 % above what the noise
   alone leaves); LM solve time (model build apart; 0.1 s would allow ten recalibrations a
   second) and its ratio to the paper's 95.9 s (LDPSO-BT) and 164.9 s (PSO).
2. PSO vs LDPSO-BT at an equal budget of cost evaluations: wall time and evaluations until the
   max held-out error (vs the true positions) first drops to 0.2 mm, over several seeds.
3. Held-out error vs number of poses, random poses vs D-optimal poses chosen from 500 random
   candidates (``select_poses``, what ``robocosim select-poses`` runs), and the time per solve
   (the whole ``calibrate`` call and the LM iterations alone), as a table.
4. Unknown base and tool frames from identity (registration + LM) against the same fit with the
   true frames given: held-out error and time.

Noise floor: the held-out residual against *noisy* held-out measurements cannot go below the
measurement noise, sigma per axis; we print RMS per axis / sigma (1.0: nothing left but the
noise; 1.10: the calibrated model adds 10 % to it), and also the
error against the true positions. Run: ``.venv/bin/python bench/bench_calibration.py``.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from calibration.calibrate import calibrate, check_identifiable, pose_errors, select_poses
from calibration.measurements import Measurements
from calibration.models import make_model
from calibration.residual import build_problem, selection_matrix
from calibration.simulate import tracker_measurements, true_poses
from calibration.solvers import LdpsoBtOptions, PsoOptions, solve_lm
from calibration.solvers.swarm import ldpso_bt_evaluations
from plant.catalog import load_robot

SIGMA = 1e-5
PAPER_LDPSO, PAPER_PSO = 95.90, 164.91


def lm_case(nominal, true, rng):
    """Case 1 of the module docstring."""
    q = nominal.random_configurations(50, rng)
    train = tracker_measurements(true, q, SIGMA, rng)
    q_hold = nominal.random_configurations(500, rng)
    hold = tracker_measurements(true, q_hold, SIGMA, rng)
    hold_true = Measurements.from_poses(q_hold, true_poses(true, q_hold), False)
    t0 = time.perf_counter()
    model = make_model("dh", nominal)
    ident = check_identifiable(model, train)
    problem = build_problem(model, train, free=ident.identifiable)
    build = time.perf_counter() - t0
    times = []
    for _ in range(20):
        t1 = time.perf_counter()
        sol = solve_lm(problem, np.zeros(problem.nx))
        times.append(time.perf_counter() - t1)
    x = selection_matrix(model, ident.identifiable) @ sol.x
    dp, _ = pose_errors(model, x, hold)
    dpt, _ = pose_errors(model, x, hold_true)
    rms_axis = float(np.sqrt(np.mean(dp**2)))
    t_lm = float(np.median(times))
    print("== 1. KR5 seed case, 50 poses, sigma = 0.01 mm, LM (19 identifiable DH errors) ==")
    print(f"model build (error model + identifiability + residual/Jacobian): {build:.3f} s")
    print(f"LM solve: median {t_lm * 1e3:.2f} ms over 20 runs ({sol.iterations} iterations)")
    print(
        f"held-out (500 poses) RMS per axis vs noisy measurements: {rms_axis * 1e3:.5f} mm "
        f"= {rms_axis / SIGMA:.3f} x noise floor (1.0: only the noise is left)"
    )
    print(
        f"held-out RMS 3D error vs true positions: "
        f"{np.sqrt(np.mean(np.sum(dpt**2, 1))) * 1e3:.5f} mm, max {np.abs(dpt).max() * 1e3:.5f} mm"
    )
    print(
        f"ratio paper/LM: LDPSO-BT {PAPER_LDPSO} s / {t_lm * 1e3:.2f} ms = "
        f"{PAPER_LDPSO / t_lm:.0f}x, "
        f"PSO {PAPER_PSO} s / {t_lm * 1e3:.2f} ms = {PAPER_PSO / t_lm:.0f}x"
    )
    return train, model


def first_reach(model, res, free, test, threshold):
    """(iteration, evaluations, seconds) when the max held-out error first is <= threshold."""
    S = selection_matrix(model, free)
    for k, xk in enumerate(res.history_x):
        dp, _ = pose_errors(model, S @ xk, test)
        if np.abs(dp).max() <= threshold:
            return k + 1, res.history_evaluations[k], res.history_seconds[k]
    return None


def swarm_case(nominal, true, train, model, rng, seeds=5, threshold=2e-4):
    """Case 2 of the module docstring."""
    q_test = nominal.random_configurations(30, rng)
    test = Measurements.from_poses(q_test, true_poses(true, q_test), False)
    pso_o = PsoOptions(particles=60, iterations=500)
    budget = pso_o.particles * (pso_o.iterations + 1)
    ld_o = LdpsoBtOptions(iterations=500)
    while ldpso_bt_evaluations(ld_o) < budget:
        ld_o = LdpsoBtOptions(iterations=ld_o.iterations + 10)
    print(
        f"\n== 2. PSO vs LDPSO-BT at equal budget, threshold max held-out |X|,|Y|,|Z| "
        f"<= {threshold * 1e3} mm =="
    )
    print(
        f"budget: PSO {pso_o.particles} x {pso_o.iterations} = {budget} evaluations; "
        f"LDPSO-BT {ld_o.iterations} iterations = {ldpso_bt_evaluations(ld_o)} evaluations"
    )
    summary = {}
    for method, opts in (("pso", pso_o), ("ldpso-bt", ld_o)):
        hits, finals, walls = [], [], []
        for seed in range(seeds):
            kw = {"pso": opts} if method == "pso" else {"ldpso": opts}
            res = calibrate(model, train, method, seed=seed, **kw)
            dp, _ = pose_errors(model, res.x, test)
            finals.append(np.abs(dp).max())
            walls.append(res.solver.seconds)
            hit = first_reach(model, res.solver, res.free, test, threshold)
            hits.append(hit)
            where = (
                "not reached"
                if hit is None
                else f"reached at iteration {hit[0]}, {hit[1]} evaluations, {hit[2]:.3f} s"
            )
            print(
                f"{method:9s} seed {seed}: {where}; final max error {finals[-1] * 1e3:.4f} mm, "
                f"total {walls[-1]:.2f} s, {res.solver.evaluations} evaluations"
            )
        reached = [h for h in hits if h is not None]
        summary[method] = (reached, finals, walls)
        if reached:
            print(
                f"{method:9s}: reached in {len(reached)}/{seeds} seeds; median "
                f"{np.median([h[1] for h in reached]):.0f} evaluations, "
                f"{np.median([h[2] for h in reached]):.3f} s to threshold; median final max "
                f"error {np.median(finals) * 1e3:.4f} mm; "
                f"median total time {np.median(walls):.2f} s"
            )
        else:
            print(
                f"{method:9s}: never reached in {seeds} seeds; median final max error "
                f"{np.median(finals) * 1e3:.4f} mm"
            )
    p, ld = summary["pso"], summary["ldpso-bt"]
    if p[0] and ld[0]:
        ratio = np.median([h[2] for h in ld[0]]) / np.median([h[2] for h in p[0]])
        print(f"time-to-threshold ratio LDPSO-BT / PSO (medians): {ratio:.2f}")


def _rms_mm(model, x, meas) -> float:
    dp, _ = pose_errors(model, x, meas)
    return float(np.sqrt(np.mean(np.sum(dp**2, axis=1)))) * 1e3


def pose_count_case(nominal, true, rng, counts=(20, 30, 50, 80), repeats=5) -> None:
    """Case 3 of the module docstring."""
    model = make_model("dh", nominal)
    cand_q = nominal.random_configurations(500, rng)
    cand = Measurements(cand_q, np.zeros((500, 3)))
    q_hold = nominal.random_configurations(300, rng)
    hold = Measurements.from_poses(q_hold, true_poses(true, q_hold), False)
    print("\n== 3. held-out error (300 poses, vs true positions) vs number of poses, "
          f"sigma = {SIGMA * 1e3:g} mm, LM, {repeats} draws each ==")
    print("| poses | random RMS [mm] | D-optimal RMS [mm] | random / D-optimal | "
          "select [s] | calibrate [s] | LM solve [ms] |")
    print("|---|---|---|---|---|---|---|")
    for n in counts:
        t0 = time.perf_counter()
        chosen = select_poses(model, cand, n)
        t_sel = time.perf_counter() - t0
        rnd, opt, t_cal, t_lm = [], [], [], []
        for _ in range(repeats):
            q_r = cand_q[rng.choice(500, n, replace=False)]
            for q, out in ((q_r, rnd), (cand_q[chosen], opt)):
                meas = tracker_measurements(true, q, SIGMA, rng)
                t1 = time.perf_counter()
                res = calibrate(model, meas, "lm", sigma_position=SIGMA)
                t_cal.append(time.perf_counter() - t1)
                t_lm.append(res.solver.seconds)
                out.append(_rms_mm(model, res.x, hold))
        ratio = np.mean(rnd) / np.mean(opt)
        print(f"| {n} | {np.mean(rnd):.5f} | {np.mean(opt):.5f} | {ratio:.2f} "
              f"| {t_sel:.3f} | {np.median(t_cal):.3f} | {np.median(t_lm) * 1e3:.2f} |")


def frames_case(nominal, true, rng, n=50) -> None:
    """Case 4 of the module docstring."""
    from plant.robot import vector_to_frame

    B = vector_to_frame(np.array([-2.6, 1.9, 0.4, 2.4, 0.9, -2.7]))
    X = vector_to_frame(np.array([0.12, -0.15, 0.08, -2.2, 1.1, 2.9]))
    true = replace(true, base=B, tool=X)
    q = nominal.random_configurations(n, rng)
    q_hold = nominal.random_configurations(300, rng)
    hold = Measurements.from_poses(q_hold, true_poses(true, q_hold), False)
    meas = tracker_measurements(true, q, SIGMA, rng)
    print(f"\n== 4. unknown base and tool (metres / radians off identity), {n} poses ==")
    print("| case | free parameters | held-out RMS [mm] | calibrate [s] | warnings |")
    print("|---|---|---|---|---|")
    cases = (
        ("frames unknown, registration", make_model("dh", nominal, base=True, tool=True), True),
        ("frames unknown, no registration", make_model("dh", nominal, base=True, tool=True),
         False),
        ("true frames given", make_model("dh", replace(nominal, base=B, tool=X)), True),
    )
    for label, model, reg in cases:
        t0 = time.perf_counter()
        res = calibrate(model, meas, "lm", sigma_position=SIGMA, registration=reg)
        t = time.perf_counter() - t0
        print(f"| {label} | {len(res.free)} | {_rms_mm(model, res.x, hold):.5f} | {t:.3f} | "
              f"{len(res.warnings)} |")


def main() -> None:
    nominal, true = load_robot("kr5_arc"), load_robot("kr5_arc_true")
    rng = np.random.default_rng(2026)
    train, model = lm_case(nominal, true, rng)
    swarm_case(nominal, true, train, model, rng)
    pose_count_case(nominal, true, rng)
    frames_case(nominal, true, rng)


if __name__ == "__main__":
    main()
