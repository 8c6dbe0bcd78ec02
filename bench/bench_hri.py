"""HRI scenario speed: monolithic reference vs co-simulation of the Python / native FMUs (prints
figures).

    .venv/bin/python bench/bench_hri.py [--fmus build/fmus] [--stop 12] [--repeat 1]

For the 10 ms (``configs/hri_kr5.toml``) and 1 ms (``configs/hri_kr5_1ms.toml``) scenarios,
Jacobi, 12 s simulated, one core: the monolithic reference (``controllers.monolithic``, compiled
functions of ``plant.compiled``) and the co-simulation of the five Python FMUs through the
master (``cosim.engine.master.run``, fmpy). Each measurement runs in a fresh Python process,
so each pays its own imports; the figures are

- ``setup``: importing ``controllers.monolithic`` and building the components (monolithic) /
  instantiating and initialising the FMUs (co-simulation); imports included on both sides (the
  same python-control import, ~1 s, is in both);
- ``loop``: the stepping loop alone;
- ``total`` = setup + loop, and the real-time factors ``simulated / loop`` and
  ``simulated / total`` (the latter is what ``robocosim run`` prints);
- the ratio co-simulation / monolithic of the loop and total wall times;
- ``native``: the co-simulation on the five native C FMUs (``<name>Native.fmu``), the ratio
  co-simulation / native (10: the native FMUs run the same co-simulation in a tenth of the
  time) and native / monolithic (below 1: the native co-simulation is faster than the
  monolithic reference);
- ``cosim*``: the co-simulation again with python-control imported before the clock starts
  (``controllers.lqr`` imports it at module level, ~1 s, and every FMU but RobotPlant pulls it
  in through ``controllers.scenario`` -> ``controllers.ioic``): what the setup costs without it.

Needs the FMUs built (``python -m fmus.build --out build/fmus``) and, for compiled functions, the
per-user cache of ``plant.compiled`` (filled by that build).
"""

from __future__ import annotations

import argparse
import gc
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CONFIGS = {0.01: ROOT / "configs" / "hri_kr5.toml", 0.001: ROOT / "configs" / "hri_kr5_1ms.toml"}


def monolithic(step: float, stop: float) -> dict:
    t0 = time.perf_counter()
    from controllers.monolithic import run_monolithic
    from controllers.scenario import default_scenario

    t_import = time.perf_counter() - t0
    r = run_monolithic(default_scenario(step, stop), "jacobi", stop)
    m = r["meta"]
    return {"setup": t_import + m["setup_time"], "loop": m["wall_time"], "imports": t_import}


#: Python FMUs that have a native C variant (``<name>Native.fmu``, fmus/native/).
NATIVE = ("RobotPlant", "TrajectoryController", "Human", "JointDisturbance", "ImpedanceController")


def cosim(
    step: float, stop: float, fmus: Path, preimport: bool = False, native: bool = False
) -> dict:
    import tomllib

    if preimport:
        import control  # noqa: F401

    from cosim.config.schema import config_from_dict
    from cosim.config.validate import validate
    from cosim.engine.master import run
    from cosim.engine.observers import Observer

    class Timer(Observer):
        def started(self, system, execution) -> None:
            self.t_start = time.perf_counter()

        def sampled(self, k: int, t: float) -> None:
            if k == 0:
                self.t_first = time.perf_counter()

        def finished(self, k: int, t: float, error) -> None:
            self.t_end = time.perf_counter()

    path = CONFIGS[step]
    data = tomllib.loads(path.read_text())
    for inst in data["instances"].values():
        stem = Path(inst["fmu"]).stem
        name = f"{stem}Native.fmu" if native and stem in NATIVE else f"{stem}.fmu"
        inst["fmu"] = str(fmus / name)
    data["simulation"]["stop"] = stop
    cfg, problems = config_from_dict(data, path)
    problems.raise_if_errors()
    system = validate(cfg, problems)
    timer = Timer()
    result = run(system, observers=[timer])
    if not result.ok:
        raise SystemExit(f"co-simulation failed: {result.error}")
    figures = {"setup": timer.t_first - timer.t_start, "loop": timer.t_end - timer.t_first}
    # Free the run (FMU instances, fmpy slaves, callbacks) here, not in the interpreter's
    # shutdown: left to it, 2 to 10 of 10 runs here aborted at exit ("corrupted double-linked
    # list", after the figures were out); with this, none did.
    del result, system, cfg, problems
    gc.collect()
    return figures


def measure(kind: str, step: float, stop: float, fmus: Path) -> dict:
    """Run one measurement in a fresh process (``--one KIND``); returns its figures."""
    cmd = [sys.executable, __file__, "--one", kind, "--step", repr(step), "--stop", repr(stop)]
    if kind == "cosim*":
        cmd[3] = "cosim"
        cmd.append("--preimport")
    if kind == "native":
        cmd[3] = "cosim"
        cmd.append("--native")
    proc = subprocess.run([*cmd, "--fmus", str(fmus)], capture_output=True, text=True, cwd=ROOT)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if not lines:
        raise SystemExit(f"{kind} at {step} s failed:\n{proc.stdout}\n{proc.stderr[-3000:]}")
    figures = json.loads(lines[-1][len("RESULT ") :])
    if proc.returncode != 0:  # the run finished (figures printed), the process exit did not
        tail = proc.stderr.strip().splitlines()[-1:] or [""]
        print(
            f"  note: {kind} {step:g} s: the process ended with {proc.returncode} after the "
            f"run: {tail[0]}"
        )
        figures["exit"] = proc.returncode
    return figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "build" / "fmus")
    parser.add_argument("--stop", type=float, default=12.0, help="simulated time [s]")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each; the best is shown")
    parser.add_argument("--one", choices=("monolithic", "cosim"), help=argparse.SUPPRESS)
    parser.add_argument("--preimport", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--native", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--step", type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one:
        figures = (
            monolithic(args.step, args.stop)
            if args.one == "monolithic"
            else cosim(args.step, args.stop, args.fmus, args.preimport, args.native)
        )
        print("RESULT", json.dumps(figures))
        return 0
    names = (
        "Human",
        "RobotPlant",
        "ImpedanceController",
        "TrajectoryController",
        "JointDisturbance",
    )
    missing = [p for p in names if not (args.fmus / f"{p}.fmu").is_file()]
    if missing:
        print(f"missing FMUs in {args.fmus}: {missing}; run python -m fmus.build", file=sys.stderr)
        return 2
    print(f"HRI scenario, Jacobi, {args.stop:g} s simulated, best of {args.repeat}")
    header = f"{'step':>6} {'what':12} {'setup s':>8} {'loop s':>8} {'total s':>8} "
    print(header + f"{'RTF loop':>9} {'RTF total':>10}")
    for step in (0.01, 0.001):
        res = {}
        for kind in ("monolithic", "cosim", "cosim*", "native"):
            runs = [measure(kind, step, args.stop, args.fmus) for _ in range(args.repeat)]
            best = min(runs, key=lambda r: r["setup"] + r["loop"])
            best["total"] = best["setup"] + best["loop"]
            res[kind] = best
            print(
                f"{step * 1e3:4g}ms {kind:12} {best['setup']:8.3f} {best['loop']:8.3f} "
                f"{best['total']:8.3f} {args.stop / best['loop']:9.2f} "
                f"{args.stop / best['total']:10.2f}"
            )
        m = res["monolithic"]
        for kind in ("cosim", "cosim*", "native"):
            c = res[kind]
            print(
                f"{step * 1e3:4g}ms ratio {kind}/monolithic: loop {c['loop'] / m['loop']:.2f}, "
                f"total {c['total'] / m['total']:.2f}"
            )
        c, n = res["cosim"], res["native"]
        print(
            f"{step * 1e3:4g}ms ratio cosim/native: loop {c['loop'] / n['loop']:.2f}, "
            f"total {c['total'] / n['total']:.2f} (10: native in a tenth of the time)"
        )
        print(
            f"{step * 1e3:4g}ms native faster than monolithic (loop): "
            f"{'yes' if n['loop'] < m['loop'] else 'NO'} ({m['loop'] / n['loop']:.2f}x)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
