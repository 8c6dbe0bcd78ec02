"""FMU overhead and instantiation time (prints figures; not a test).

    .venv/bin/python bench/bench_fmus.py [--fmus build/fmus] [--steps 300]

For each built FMU: µs per ``doStep`` through fmpy's FMU2Slave (inputs set once, outputs not
read), and per macro step as a master does it (``fmi2SetReal`` of every input, ``doStep``,
``fmi2GetReal`` of every output), against the same step called directly on the object the shell
wraps (the ``plant.blocks`` / ``controllers`` block with the same compiled functions), and their
ratio; then the time to instantiate + initialise an instance (the first in this process, which
imports the shell and loads its functions, and the mean of the next five). Each FMU runs in its
own process (``--one NAME``) so that first-instance times are honest; a second line per FMU
(``pre-imported control``) repeats the first instantiation with python-control imported
beforehand, to show how much of it that one import is (``controllers.lqr`` imports it at
module level, and ``controllers.scenario`` -> ``controllers.ioic`` -> ``controllers.lqr``).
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
    """The object the FMU wraps, built with the FMU's default parameters and the same compiled
    functions (controllers.monolithic.scenario_functions, from the plant.compiled cache)."""
    import numpy as np

    from controllers.monolithic import scenario_functions
    from controllers.scenario import default_scenario

    sc = default_scenario()
    fns = scenario_functions(sc)
    if name == "Human":
        from controllers.components import buffered_trajectory
        from plant.blocks import HumanComponent

        K_h, K_f, K_c = sc.human_constants
        traj = buffered_trajectory(sc.trajectory, fns["task_trajectory"])
        return HumanComponent(K_h, K_f, K_c, traj, substeps=4, step_fn=fns["human_step"])
    if name == "RobotPlant":
        from plant.blocks import PlantComponent

        return PlantComponent(
            sc.plant_robot,
            sc.q0,
            substeps=4,
            step_fn=fns["plant_step"],
            output_fn=fns["plant_output"],
        )
    if name == "ImpedanceController":
        from controllers.components import ImpedanceComponent

        return ImpedanceComponent(sc.ioic, np.array(sc.trajectory.center))
    if name == "JointDisturbance":
        from plant.blocks import DisturbanceComponent

        return DisturbanceComponent(sc.disturbance, sc.plant_robot.n)
    from controllers.trajectory import TrajectoryController

    return TrajectoryController(
        sc.controller_robot, sc.ntsm, sc.ik, q0=sc.q0, step_fn=fns["ntsm_step"], ntsm_fn=fns["ntsm"]
    )


def bench_one(fmu: Path, steps: int, preimport: str | None = None) -> None:
    if preimport:
        t0 = time.perf_counter()
        __import__(preimport)
        t_pre = time.perf_counter() - t0
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    folder = extract(str(fmu), tempfile.mkdtemp(prefix="rcs_bench_"))
    name = md.modelName
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outputs = [
        v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"
    ]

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
    if preimport:
        print(
            f"{fmu.stem:28s} instantiate+init first {t_first * 1e3:7.1f} ms with {preimport} "
            f"pre-imported ({t_pre * 1e3:.0f} ms)"
        )
        first.terminate()
        first.freeInstance()
        return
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
    in_values = first.getReal(inputs) if inputs else []
    t0 = time.perf_counter()
    for k in range(20 + steps, 20 + 2 * steps):
        if inputs:
            first.setReal(inputs, in_values)
        first.doStep(k * H, H)
        first.getReal(outputs)
    us_io = (time.perf_counter() - t0) / steps * 1e6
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
        f"{fmu.stem:28s} doStep {us_fmu:7.1f} us  +set/get {us_io:7.1f} us  direct "
        f"{us_direct:7.1f} us  ratio {us_fmu / us_direct:5.2f}  instantiate+init first "
        f"{t_first * 1e3:7.1f} ms  next {t_next * 1e3:6.1f} ms"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "build" / "fmus")
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--one", help="benchmark only this FMU (in this process)")
    parser.add_argument("--preimport", help="import this module first (with --one)")
    args = parser.parse_args(argv)
    if args.one:
        bench_one(args.fmus / f"{args.one}.fmu", args.steps, args.preimport)
        return 0
    fmus = sorted(args.fmus.glob("*.fmu"))
    if not fmus:
        print(f"no FMUs in {args.fmus}; run `make fmus` first", file=sys.stderr)
        return 2
    for fmu in fmus:
        if "Native" in fmu.stem:  # the C FMUs: bench/bench_native.py
            continue
        base = [sys.executable, __file__, "--fmus", str(args.fmus), "--steps", str(args.steps)]
        subprocess.run([*base, "--one", fmu.stem], check=False)
        subprocess.run([*base, "--one", fmu.stem, "--preimport", "control"], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
