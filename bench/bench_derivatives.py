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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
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
              f"{per['auto']:.3f} µs/step: +{100 * (per['auto'] / per['off'] - 1):.1f} %")


if __name__ == "__main__":
    main()
