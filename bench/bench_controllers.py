"""Benchmark of the HRI controllers: per-call cost of the NTSM law, the IK, a whole trajectory
controller step (IK + NTSM), an IOIC step, the plant and human steps, and the monolithic
scenario's real-time factor at 10 ms and 1 ms.

    .venv/bin/python bench/bench_controllers.py [--quick]

Prints figures only (no assertions). Costs are medians of repeated timings on this machine;
run on a quiet machine for comparable numbers.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from controllers.ik import ik_function
from controllers.ioic import IoicController, IoicParameters
from controllers.monolithic import build_components, run_monolithic
from controllers.ntsm import ntsm_function
from controllers.scenario import default_scenario
from plant.compiled import BufferedCall


def per_call(fn, repeat: int, rounds: int = 5) -> float:
    """Median over ``rounds`` of the mean time of ``repeat`` calls, in µs."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        times.append((time.perf_counter() - t0) / repeat * 1e6)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter scenario runs")
    args = parser.parse_args()
    sc = default_scenario(step=0.01)
    robot = sc.controller_robot
    n = robot.n
    q = sc.q0 + 0.01
    rng = np.random.default_rng(0)

    law = ntsm_function(n)
    gains = sc.ntsm.arguments()
    p_dyn = robot.dynamic_parameters()
    args_law = [q, np.zeros(n), sc.q0, np.zeros(n), np.zeros(n), np.zeros(6), p_dyn, *gains]
    buffered = BufferedCall(law)
    for i, a in enumerate(args_law):
        buffered.args[i][:] = a
    print(f"NTSM law (n = {n}, {law.n_instructions()} instructions)")
    print(f"  plain call (numpy -> DM):  {per_call(lambda: law(*args_law), 200):8.1f} µs")
    print(f"  Function.buffer():         {per_call(buffered, 2000):8.1f} µs")

    ik = ik_function(n, sc.ik.substeps)
    ik_buf = BufferedCall(ik)
    x0 = sc.trajectory.center
    for i, a in enumerate(
        [
            sc.q0,
            x0,
            np.zeros(3),
            np.zeros(3),
            robot.kinematic_parameters(),
            sc.ik.packed(robot),
            0.01,
        ]
    ):
        ik_buf.args[i][:] = a
    print(f"IK step ({sc.ik.substeps} RK4 substeps, {ik.n_instructions()} instructions)")
    print(f"  Function.buffer():         {per_call(ik_buf, 1000):8.1f} µs")

    comps = build_components(sc)
    for name in ("ntsm", "plant", "human", "ioic"):
        c = comps[name]
        counter = iter(range(10**9))
        if name == "ioic":
            c.set_input("x", x0)
            c.set_input("x_d", x0)
        label = {
            "ntsm": "trajectory controller step (IK + NTSM)",
            "plant": "plant step",
            "human": "human step",
            "ioic": "impedance component step (IOIC learning)",
        }
        # one round of 300 steps stays inside the 4 s learning window of the IOIC
        cost = per_call(
            lambda c=c, counter=counter: c.do_step(next(counter) * 0.01, 0.01), 300, rounds=1
        )
        print(f"{label[name] + ':':42s}{cost:8.1f} µs")

    ioic = IoicController(IoicParameters.default(3))
    X = rng.normal(size=(3, 3)) * 0.01
    counter = iter(range(10**9))
    cost = per_call(lambda: ioic.step(next(counter) * 0.01, X), 300, rounds=1)
    print(f"{'IoicController.step (learning phase):':42s}{cost:8.1f} µs")

    print("Monolithic scenario, real-time factor (simulated s / wall s)")
    runs = [
        (0.01, "jacobi", 12.0),
        (0.01, "gauss-seidel", 3.0),
        (0.001, "jacobi", 3.0 if args.quick else 12.0),
        (0.001, "gauss-seidel", 3.0 if args.quick else 12.0),
    ]
    rtf = {}
    for step, algorithm, stop in runs:
        r = run_monolithic(default_scenario(step=step), algorithm, stop_time=stop)
        m = r["meta"]
        rtf[(step, algorithm)] = m["real_time_factor"]
        line = (
            f"  h = {step * 1e3:4g} ms {algorithm:12s} {stop:4g} s: "
            f"RTF {m['real_time_factor']:6.2f}"
            f"  ({m['wall_time'] / m['n_steps'] * 1e6:7.1f} µs per macro step)"
        )
        if m["learned_gain"] is not None:
            K, K_opt = m["learned_gain"], m["optimal_gain"]
            rel = np.linalg.norm(K - K_opt, axis=1) / np.linalg.norm(K_opt, axis=1)
            line += f"  learned-gain rel. error per axis {np.array2string(rel, precision=4)}"
        print(line)
    print(
        f"  ratio RTF(10 ms) / RTF(1 ms), Jacobi: "
        f"{rtf[(0.01, 'jacobi')] / rtf[(0.001, 'jacobi')]:.1f}"
    )


if __name__ == "__main__":
    main()
