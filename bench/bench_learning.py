"""Learned gain per axis in the full co-simulation of each shipped HRI config (five FMUs, fmpy).

Run: ``.venv/bin/python bench/bench_learning.py [--stop S] [--configs A.toml B.toml]``
(FMUs built by ``make fmus``). For every ``configs/hri_kr5*.toml``, with Jacobi and with
Gauss-Seidel (the configs' order), the learned gain of each axis is read off the impedance
outputs ``M_d, B_d, K_d`` at the end and compared with three references
(``AxisParameters.references``): the continuous LQR gain K* of the nominal model, the
sampled-data optimum (ZOH plant, exactly discretised cost), and the continuous LQR gain of the
plant the data come from (the co-simulated human holds the robot position over a step: a
perception delay of h/2; none when the position travels with its derivative), which is what
the data-driven iteration converges to. The cost ratio
is ``tr P_K / tr P*`` on the continuous nominal model (identity initial covariance). Figures
only, no assertions.
"""

from __future__ import annotations

import argparse
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def run_config(path: Path, algorithm: str, stop: float | None, derivatives: str | None = None):
    from cosim.config.schema import apply_overrides, load_config
    from cosim.config.validate import validate
    from cosim.engine.master import run

    cfg, problems = load_config(path)
    cfg.simulation.algorithm = algorithm
    if derivatives is not None:
        cfg.simulation.input_derivatives = derivatives
    apply_overrides(cfg, problems, stop_time=stop)
    problems.raise_if_errors()
    system = validate(cfg, problems)
    t0 = time.perf_counter()
    result = run(system)
    return system, result, time.perf_counter() - t0


def perceives_each_instant(system) -> bool:
    """The human gets the tool's position with its derivative (no h/2 perception delay)."""
    from cosim.engine.derivatives import decide

    return any(d.order and system.names[lk.dst] == "human" and lk.dst_port.name.startswith("x[")
               for lk, d in zip(system.links, decide(system), strict=True))


def column(result, name: str, i: int) -> np.ndarray:
    return result.column(f"{name}[{i + 1}]")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=None, help="stop time [s] (default: config's)")
    ap.add_argument("--configs", nargs="*", type=Path,
                    default=sorted((ROOT / "configs").glob("hri_kr5*.toml")))
    ap.add_argument("--algorithms", nargs="*", default=["jacobi", "gauss-seidel"])
    ap.add_argument("--input-derivatives", choices=["auto", "off"], default=None,
                    help="override [simulation] input_derivatives (default: the config's)")
    args = ap.parse_args(argv)

    from controllers.ioic import IoicParameters, gain_from_impedance
    from controllers.lqr import lqr_reference, lyapunov_cost

    axes = IoicParameters.default(3).axes
    print("| config | algorithm | h [ms] | axis | learned K | vs continuous K* | vs sampled-data "
          "optimum | vs data plant (h/2 human delay) | cost ratio | fallback |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    worst = {"data": 0.0, "cost": 1.0}
    for path in args.configs:
        robot = tomllib.loads(path.read_text())["instances"]["ntsm"].get("parameters", {}).get(
            "robot", "")
        if robot.endswith(".toml") and not (ROOT / robot).is_file():
            print(f"| {path.name} | skipped: {robot} missing (written by `make demo`) |")
            continue
        for algorithm in args.algorithms:
            system, result, wall = run_config(path, algorithm, args.stop,
                                              args.input_derivatives)  # fmt: skip
            if not result.ok:
                print(f"| {path.name} | {algorithm} | FAILED: {result.error} |")
                continue
            h = system.config.simulation.step
            for i, ax in enumerate(axes):
                M, B, K = (column(result, f"ioic.{n}", i)[-1] for n in ("M_d", "B_d", "K_d"))
                gain = gain_from_impedance(M, B, K)
                fallback = column(result, "ioic.fallback", i)[-1]
                refs = ax.references(h)
                if perceives_each_instant(system):  # the human is not h/2 late
                    refs["data"] = refs["continuous"]
                err = {k: np.linalg.norm(gain - v) / np.linalg.norm(v) for k, v in refs.items()}
                A, Bm = ax.matrices()
                R = np.array([[ax.R]])
                _, P_opt, _ = lqr_reference(A, Bm, ax.Q, R)
                stable = np.all(np.linalg.eigvals(A - Bm @ gain.reshape(1, 3)).real < 0)
                ratio = (np.trace(lyapunov_cost(A, Bm, ax.Q, R, gain.reshape(1, 3)))
                         / np.trace(P_opt)) if stable else float("inf")
                worst["data"] = max(worst["data"], err["data"])
                worst["cost"] = max(worst["cost"], ratio)
                print(f"| {path.name} | {algorithm} | {h * 1e3:g} | {'xyz'[i]} "
                      f"| [{gain[0]:.2f}, {gain[1]:.3f}, {gain[2]:.5f}] | {err['continuous']:.3%} "
                      f"| {err['sampled']:.3%} | {err['data']:.3%} | {ratio:.5f} "
                      f"| {'YES' if fallback else 'no'} |")
            print(f"<!-- {path.name} {algorithm}: {wall:.1f} s wall -->", flush=True)
    print(f"\nworst gain error against the data plant: {worst['data']:.3%}; "
          f"worst cost ratio: {worst['cost']:.5f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
