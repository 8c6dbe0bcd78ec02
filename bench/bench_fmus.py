"""FMU overhead and instantiation time (prints figures; not a test).

    .venv/bin/python bench/bench_fmus.py [--fmus build/fmus] [--steps 300]

For each built FMU: µs per ``doStep`` through fmpy's FMU2Slave (inputs set once, outputs not
read) against the same step called directly on the object the shell wraps (the
``controllers.components`` component, or for RobotPlant the component with the same CasADi step),
and their ratio; then the time to instantiate + initialise an instance (the first in this
process, which imports the shell and loads its functions, and the mean of the next five). Run each
FMU in its own process (``--one NAME``) so that first-instance times are honest.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

H = 0.01


def direct_component(name: str):
    """The object the FMU wraps, built with the FMU's default parameters."""
    import numpy as np

    from controllers.scenario import default_scenario

    sc = default_scenario()
    if name == "Human":
        from controllers.components import HumanComponent

        K_h, K_f, K_c = sc.human_constants
        return HumanComponent(K_h, K_f, K_c, sc.trajectory, substeps=4)
    if name == "RobotPlant":
        from controllers.components import PlantComponent

        return PlantComponent(sc.plant_robot, sc.q0, substeps=4)
    if name == "ImpedanceController":
        from controllers.components import ImpedanceComponent

        return ImpedanceComponent(sc.ioic, np.array(sc.trajectory.center))
    from controllers.trajectory import TrajectoryController

    return TrajectoryController(sc.controller_robot, sc.ntsm, sc.ik, q0=sc.q0)


def bench_one(fmu: Path, steps: int) -> None:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    folder = extract(str(fmu), tempfile.mkdtemp(prefix="rcs_bench_"))
    name = md.modelName

    def instance(i: int) -> tuple[FMU2Slave, float]:
        t0 = time.perf_counter()
        s = FMU2Slave(
            guid=md.guid,
            unzipDirectory=folder,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=f"i{i}",
        )
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        return s, time.perf_counter() - t0

    first, t_first = instance(0)
    others = [instance(i + 1) for i in range(5)]
    t_next = sum(t for _, t in others) / len(others)
    for s, _ in others:
        s.terminate()
        s.freeInstance()

    for k in range(20):  # warm-up
        first.doStep(k * H, H)
    t0 = time.perf_counter()
    for k in range(20, 20 + steps):
        first.doStep(k * H, H)
    us_fmu = (time.perf_counter() - t0) / steps * 1e6
    first.terminate()
    first.freeInstance()

    comp = direct_component(name)
    for k in range(20):
        comp.do_step(k * H, H)
    t0 = time.perf_counter()
    for k in range(20, 20 + steps):
        comp.do_step(k * H, H)
    us_direct = (time.perf_counter() - t0) / steps * 1e6
    print(
        f"{name:22s} doStep {us_fmu:8.1f} us  direct {us_direct:8.1f} us  "
        f"ratio {us_fmu / us_direct:5.2f}  instantiate+init first {t_first * 1e3:7.1f} ms  "
        f"next {t_next * 1e3:6.1f} ms"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "build" / "fmus")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--one", help="benchmark only this FMU (in this process)")
    args = parser.parse_args(argv)
    if args.one:
        bench_one(args.fmus / f"{args.one}.fmu", args.steps)
        return 0
    fmus = sorted(args.fmus.glob("*.fmu"))
    if not fmus:
        print(f"no FMUs in {args.fmus}; run `make fmus` first", file=sys.stderr)
        return 2
    for fmu in fmus:
        subprocess.run(
            [
                sys.executable,
                __file__,
                "--fmus",
                str(args.fmus),
                "--steps",
                str(args.steps),
                "--one",
                fmu.stem,
            ],
            check=False,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
