"""Benchmark: the cost of input derivatives per macro step through the kernel.

    .venv/bin/python bench/bench_derivatives.py [--steps 100000] [--repeat 5]

A three-FMU chain like bench/bench_kernel.py's, of the Lag FMU of tests/cosim/fmu_c/lag_fmu.c
(it provides output derivatives and takes input derivatives; the Van der Pol and feedthrough
FMUs of that chain do neither): a -> b -> c, 1 ms steps, every output recorded, Jacobi and
Gauss-Seidel, with ``input_derivatives = "off"`` and ``"auto"`` (two extra FMI calls per
connection and macro step: fmi2GetRealOutputDerivatives and fmi2SetRealInputDerivatives, and in
Gauss-Seidel one fmi2SetReal more for the shifted value). A figure is the slope between a run
of ``steps`` and one of ``steps / 5`` steps, each the best of ``repeat`` runs with the variants
interleaved in this process, so loading cancels and the ratios come from one run.

Then the all-native HRI scenario (``configs/hri_kr5_native.toml``, 10 ms; FMUs built by
``make fmus``), where the plant's ``x`` goes to the human with its derivative: the same
comparison per macro step in CPU time (the FMUs' work dominates, and the machine may be
shared), from runs to 2.4 s and to 12 s.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

H = 1e-3


def config(folder: Path, lag: Path, algorithm: str, derivatives: str, steps: int) -> Path:
    text = f"""
connections = ["a.y -> b.u", "b.y -> c.u"]
[simulation]
stop = {steps * H}
step = {H}
algorithm = "{algorithm}"
input_derivatives = "{derivatives}"
[instances.a]
fmu = "{lag}"
parameters = {{ x0 = 1.0 }}
[instances.b]
fmu = "{lag}"
[instances.c]
fmu = "{lag}"
[outputs]
variables = ["a.y", "b.y", "c.y"]
"""
    path = folder / f"chain_{algorithm}_{derivatives}_{steps}.toml"
    path.write_text(text)
    return path


def seconds(cfg: Path) -> float:
    from cosim.config.validate import load_and_validate
    from cosim.engine.master import Master

    m = Master(load_and_validate(cfg))
    m.kernel = True
    t0 = time.perf_counter()
    r = m.run()
    dt = time.perf_counter() - t0
    assert r.ok and m.stepping == "kernel", (r.error, m.stepping)
    return dt


def hri_seconds(algorithm: str, derivatives: str, stop: float) -> float:
    """CPU time of configs/hri_kr5_native.toml (five native FMUs) to ``stop`` in the kernel."""
    from cosim.config.validate import load_and_validate
    from cosim.engine.master import Master

    system = load_and_validate(ROOT / "configs" / "hri_kr5_native.toml", stop_time=stop)
    system.config.simulation.algorithm = algorithm
    system.config.simulation.input_derivatives = derivatives
    m = Master(system)
    m.kernel = True
    t0 = time.process_time()
    r = m.run()
    dt = time.process_time() - t0
    assert r.ok and m.stepping == "kernel", (r.error, m.stepping)
    return dt


def hri(repeat: int) -> None:
    """The all-native HRI scenario, 10 ms: per macro step, the slope between 12 s and 2.4 s."""
    import warnings

    stops = (2.4, 12.0)
    best: dict[tuple[str, str, float], float] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the IOIC's notes on its learning data
        for _ in range(repeat):
            for a in ("jacobi", "gauss-seidel"):
                for d in ("off", "auto"):
                    for stop in stops:
                        dt = hri_seconds(a, d, stop)
                        best[(a, d, stop)] = min(best.get((a, d, stop), float("inf")), dt)
    steps = round((stops[1] - stops[0]) / 0.01)
    print(f"configs/hri_kr5_native.toml (five native FMUs, 10 ms), kernel, best of {repeat}")
    for a in ("jacobi", "gauss-seidel"):
        per = {d: (best[(a, d, stops[1])] - best[(a, d, stops[0])]) / steps * 1e6
               for d in ("off", "auto")}  # fmt: skip
        print(f"  {a:<13} values only {per['off']:.1f} µs/step (CPU), with derivatives "
              f"{per['auto']:.1f} µs/step: {100 * (per['auto'] / per['off'] - 1):+.1f} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--hri-repeat", type=int, default=3,
                    help="best of this many runs of the HRI scenario (0: skip it)")
    args = ap.parse_args()
    if args.hri_repeat:
        hri(args.hri_repeat)
    from tests.cosim.c_fmus import build_all

    lag = build_all("lag_fmu")["Lag"]
    steps, small = args.steps, args.steps // 5
    with tempfile.TemporaryDirectory(prefix="rcs_bench_der_") as tmp:
        folder = Path(tmp)
        variants = [(a, d) for a in ("jacobi", "gauss-seidel") for d in ("off", "auto")]
        best: dict[tuple[str, str, int], float] = {}
        for _ in range(args.repeat):
            for a, d in variants:
                for n in (small, steps):
                    dt = seconds(config(folder, lag, a, d, n))
                    best[(a, d, n)] = min(best.get((a, d, n), float("inf")), dt)
    print(f"three Lag FMUs in a chain, {steps} macro steps of {H:g} s, kernel, best of "
          f"{args.repeat}")
    for a in ("jacobi", "gauss-seidel"):
        per = {d: (best[(a, d, steps)] - best[(a, d, small)]) / (steps - small) * 1e6
               for d in ("off", "auto")}  # fmt: skip
        print(f"  {a:<13} values only {per['off']:.3f} µs/step, with derivatives "
              f"{per['auto']:.3f} µs/step: {100 * (per['auto'] / per['off'] - 1):+.1f} %")


if __name__ == "__main__":
    main()
