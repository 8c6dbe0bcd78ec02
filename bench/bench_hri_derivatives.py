"""Benchmark: the cost of input derivatives per macro step in the all-native HRI scenario.

    .venv/bin/python bench/bench_hri_derivatives.py [--stop 4.0] [--repeat 3]

``configs/hri_kr5_native.toml`` (10 ms, Jacobi, the five native FMUs) through the kernel with
``input_derivatives = "off"`` and ``"auto"``. With ``"auto"`` the plant gives the derivatives
of ``x``, ``v``, ``q``, ``qd`` (the last an evaluation of the forward dynamics, ``v`` one of the
tool outputs' forward mode), the impedance controller those of ``x_r``, ``v_r``, ``a_r``, and
the human, impedance and trajectory controllers integrate with them (``validate`` lists the
connections). A figure is the slope between a run to ``stop`` and one to ``stop / 4``, each the
best of ``repeat`` runs with the variants interleaved in this process, so loading and the
learning window's policy iteration cancel and the ratio comes from one run.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def config(folder: Path, derivatives: str, stop: float) -> Path:
    """The native HRI config with ``stop`` and ``input_derivatives`` set, in ``folder``."""
    text = (ROOT / "configs" / "hri_kr5_native.toml").read_text()
    text = text.replace('"../build/fmus/', f'"{ROOT}/build/fmus/')
    text = re.sub(r"(?m)^stop = .*$", f"stop = {stop}\ninput_derivatives = \"{derivatives}\"", text)
    path = folder / f"hri_{derivatives}_{stop}.toml"
    path.write_text(text)
    return path


def seconds(cfg: Path) -> float:
    """Wall time [s] of one kernel run of ``cfg``."""
    from cosim.master import Master
    from cosim.validate import load_and_validate

    m = Master(load_and_validate(cfg))
    m.kernel = True
    t0 = time.perf_counter()
    r = m.run()
    dt = time.perf_counter() - t0
    assert r.ok and m.stepping == "kernel", (r.error, m.stepping)
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    h = 0.01
    stops = (args.stop / 4, args.stop)
    with tempfile.TemporaryDirectory(prefix="rcs_bench_hri_der_") as tmp:
        folder = Path(tmp)
        best: dict[tuple[str, float], float] = {}
        for _ in range(args.repeat):
            for d in ("off", "auto"):
                for stop in stops:
                    dt = seconds(config(folder, d, stop))
                    best[(d, stop)] = min(best.get((d, stop), float("inf")), dt)
    steps = round((stops[1] - stops[0]) / h)
    per = {d: (best[(d, stops[1])] - best[(d, stops[0])]) / steps * 1e6 for d in ("off", "auto")}
    print(f"all-native HRI scenario (hri_kr5_native.toml), 10 ms, kernel, best of {args.repeat}")
    print(f"  values only {per['off']:.2f} µs/step, with derivatives {per['auto']:.2f} µs/step: "
          f"+{100 * (per['auto'] / per['off'] - 1):.1f} %")


if __name__ == "__main__":
    main()
