"""Native vs Python FMUs: µs per doStep and the real-time factor of hri_kr5 (prints figures).

    .venv/bin/python bench/bench_native.py [--fmus build/fmus] [--steps 2000] [--stop 12]
                                           [--repeat 5]

1. RobotPlant (6 DOF, RK4, 4 substeps per 10 ms step), TrajectoryController, Human and
   JointDisturbance: µs per ``doStep`` through fmpy's FMU2Slave (inputs set once), native
   against pythonfmu, and their ratio, in one process; then the native FMU from a C host
   (fmus/native/harness.c, inputs set every step), which is the cost a non-Python host sees.
   10 µs for the plant would be 1 % of a 1 kHz loop's step.
   The ImpedanceController (IOIC) in an ideal outer loop (robot at the reference, nominal human,
   inputs set every step, so that the learning window fills with usable data): µs per doStep
   while learning, for the one step that runs the whole policy iteration (rank check and every
   iteration of the three axes), and while blending; native against pythonfmu. For a 1 kHz loop
   (1 ms per step), 10 µs outside the iteration is 1 % of a step, and 1 ms for the iteration
   step is the whole of one step.
2. configs/hri_kr5.toml through the master (cosim.engine.master.run): the real-time factor with the
   Python FMUs only, with the native plant and NTSM, with the native human too, with every
   native FMU but the IOIC, and all five native, and the µs per doStep of every FMU of that
   system measured alone, which shows where the wall time goes. 50x real time: the 12 s
   scenario in a quarter of a second.
Build first: ``make fmus`` (or ``python -m fmus.build`` and ``python -m fmus.native.build``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

H = 0.01
PAIRS = {
    "RobotPlant": "RobotPlantNative",
    "TrajectoryController": "TrajectoryControllerNative",
    "Human": "HumanNative",
    "JointDisturbance": "JointDisturbanceNative",
}
#: hri_kr5 instance -> its native FMU
NATIVE = {
    "plant": "RobotPlantNative",
    "ntsm": "TrajectoryControllerNative",
    "human": "HumanNative",
    "disturbance": "JointDisturbanceNative",
    "ioic": "ImpedanceControllerNative",
}


def us_per_step(fmu: Path, steps: int, substeps: int | None = None) -> float:
    """Mean µs per fmi2DoStep through fmpy (after 20 warm-up steps); ``substeps`` sets that
    parameter when given."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    folder = extract(str(fmu), tempfile.mkdtemp(prefix="rcs_bench_"))
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=folder,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if substeps is not None:
        s.setInteger([vr["substeps"]], [substeps])
    s.exitInitializationMode()
    if "tau[2]" in vr and md.modelName == "RobotPlant":
        s.setReal([vr["tau[2]"], vr["tau[3]"]], [20.0, 10.0])
    for k in range(20):
        s.doStep(k * H, H)
    t0 = time.perf_counter()
    for k in range(20, 20 + steps):
        s.doStep(k * H, H)
    dt = time.perf_counter() - t0
    s.terminate()
    s.freeInstance()
    return dt / steps * 1e6


def ioic_us(fmu: Path, steps: int = 600) -> dict[str, float]:
    """µs per doStep of an ImpedanceController FMU by phase, in an ideal outer loop: the robot
    at the reference (x = x_r, v = v_r), the nominal human K_h f' + K_f f = K_c (x_d - x)
    discretised exactly, x_d a sinusoid per axis. Only ``doStep`` is timed. Returns the median
    µs while learning and while blending, and the µs of the step that ran the iteration."""
    import numpy as np
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from controllers import defaults

    md = read_model_description(str(fmu))
    folder = extract(str(fmu), tempfile.mkdtemp(prefix="rcs_bench_"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [vr[f"{p}[{i}]"] for p in ("x", "v", "f", "x_d", "v_d", "a_d") for i in (1, 2, 3)]
    outs = [vr[f"{p}[{i}]"] for p in ("x_r", "v_r") for i in (1, 2, 3)] + [vr["phase"]]
    hp = defaults.HUMAN
    decay = np.exp(-hp["K_f"] * H / hp["K_h"])
    w, x0 = np.array([1.3, 2.1, 0.7]), np.array([0.6, 0.0, 0.4])
    f = np.zeros(3)
    times: dict[str, list[float]] = {"learning": [], "iteration": [], "blending": []}
    phase = 0.0
    for k in range(steps):
        t = k * H
        o = s.getReal(outs)
        xr, vr_ = np.array(o[0:3]), np.array(o[3:6])
        xd = x0 + 0.03 * np.sin(w * t)
        vd, ad = 0.03 * w * np.cos(w * t), -0.03 * w**2 * np.sin(w * t)
        s.setReal(ins, [*xr, *vr_, *f, *xd, *vd, *ad])
        t0 = time.perf_counter()
        s.doStep(t, H)
        dt = (time.perf_counter() - t0) * 1e6
        new_phase = s.getReal([vr["phase"]])[0]
        if phase == 0.0 and new_phase >= 1.0:
            times["iteration"].append(dt)
        elif k >= 20:
            times["learning" if new_phase == 0.0 else "blending"].append(dt)
        phase = new_phase
        f = decay * f + (1 - decay) * hp["K_c"] / hp["K_f"] * (xd - xr)
    s.terminate()
    s.freeInstance()
    return {k: float(np.median(v)) if v else float("nan") for k, v in times.items()}


def harness_us(fmu: Path, steps: int) -> float:
    """µs per doStep of the native FMU driven by the C harness (no Python in the loop)."""
    from fmpy import extract, read_model_description

    from fmus.native.build import HERE, compiler, fmi_headers

    md = read_model_description(str(fmu))
    folder = extract(str(fmu), tempfile.mkdtemp(prefix="rcs_bench_"))
    exe = Path(folder) / "harness"
    cmd = [compiler(), "-O2", "-I", str(fmi_headers()), str(HERE / "harness.c"), "-o", str(exe)]
    subprocess.run([*cmd, "-ldl"], check=True)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    out = [vr[v.name] for v in md.modelVariables if v.causality == "output"][:3]
    args = [str(exe), folder, md.coSimulation.modelIdentifier, md.guid, str(2 * steps), repr(H)]
    args.append(",".join(map(str, out)))
    if md.modelName == "RobotPlant":
        args += [f"{vr['tau[2]']}=20.0", f"{vr['tau[3]']}=10.0"]
    proc = subprocess.run(args, capture_output=True, text=True, check=True)
    line = [x for x in proc.stdout.splitlines() if x.startswith("US_PER_STEP")][-1]
    return float(line.split()[1])


def rtf(config: Path, fmus: Path, native: set[str], stop: float) -> tuple[float, dict]:
    """Real-time factor of ``config`` with the instances in ``native`` on native FMUs."""
    import tomli_w

    from cosim.config.validate import load_and_validate
    from cosim.engine.master import run

    data = tomllib.loads(config.read_text())
    for name, inst in data["instances"].items():
        inst["fmu"] = str(
            fmus / f"{NATIVE[name]}.fmu" if name in native else (config.parent / inst["fmu"])
        )
    data.pop("plots", None)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / config.name
        path.write_text(tomli_w.dumps(data))
        result = run(load_and_validate(path, stop_time=stop))
    if not result.ok:
        raise SystemExit(f"run failed: {result.error}")
    return result.summary["real_time_factor"], result.summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--fmus", type=Path, default=ROOT / "build" / "fmus")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--stop", type=float, default=12.0, help="simulated time of hri_kr5 [s]")
    parser.add_argument("--repeat", type=int, default=5, help="runs of hri_kr5 per variant")
    args = parser.parse_args()

    print(f"1. µs per doStep (h = {H} s), {args.steps} steps, fmpy FMU2Slave host")
    print(f"{'model':<22}{'python':>10}{'native':>10}{'ratio':>8}{'native, C host':>16}")
    for py, nat in PAIRS.items():
        t_py = us_per_step(args.fmus / f"{py}.fmu", max(args.steps // 10, 50))
        t_nat = us_per_step(args.fmus / f"{nat}.fmu", args.steps)
        t_c = harness_us(args.fmus / f"{nat}.fmu", args.steps)
        print(f"{py:<22}{t_py:>10.2f}{t_nat:>10.2f}{t_py / t_nat:>8.1f}{t_c:>16.2f}")
    t_py, t_nat = ioic_us(args.fmus / "ImpedanceController.fmu"), ioic_us(
        args.fmus / "ImpedanceControllerNative.fmu"
    )
    budget = {  # what a native step's time means for a 1 kHz loop (1000 us per step)
        "learning": "10 µs: 1 % of a 1 kHz step",
        "iteration": "1000 µs: one whole 1 kHz step, once per policy iteration",
        "blending": "10 µs: 1 % of a 1 kHz step",
    }
    for phase, meaning in budget.items():
        label = f"IOIC {phase}"
        print(f"{label:<22}{t_py[phase]:>10.2f}{t_nat[phase]:>10.2f}"
              f"{t_py[phase] / t_nat[phase]:>8.1f}{'':>16}   ({meaning})")
    for k in (1, 2, 8):
        t_py = us_per_step(args.fmus / "RobotPlant.fmu", max(args.steps // 10, 50), substeps=k)
        t_nat = us_per_step(args.fmus / "RobotPlantNative.fmu", args.steps, substeps=k)
        label = f"RobotPlant substeps={k}"
        print(f"{label:<22}{t_py:>10.2f}{t_nat:>10.2f}{t_py / t_nat:>8.1f}{'':>16}")

    config = ROOT / "configs" / "hri_kr5.toml"
    if not config.is_file():
        print("\n2. configs/hri_kr5.toml not found: skipped")
        return
    print(f"\n2. {config.relative_to(ROOT)}, {args.stop:g} s simulated, cosim.engine.master.run")
    cases = (
        ("all Python FMUs", set()),
        ("native plant + ntsm", {"plant", "ntsm"}),
        ("native plant + ntsm + human", {"plant", "ntsm", "human"}),
        ("native all but the IOIC", {"plant", "ntsm", "human", "disturbance"}),
        ("all five native", {"plant", "ntsm", "human", "disturbance", "ioic"}),
    )
    print(f"   real-time factor over {args.repeat} runs each (median, min-max):")
    for label, native in cases:
        factors = sorted(rtf(config, args.fmus, native, args.stop)[0] for _ in range(args.repeat))
        median = factors[len(factors) // 2]
        print(f"   {label:<30} {median:8.1f}x  ({factors[0]:.1f}-{factors[-1]:.1f}x)")
    print("   µs per doStep of each FMU of the system, alone:")
    data = tomllib.loads(config.read_text())
    for name, inst in data["instances"].items():
        fmu = (config.parent / inst["fmu"]).resolve()
        t = us_per_step(fmu, 200)
        print(f"   {name:<12} {fmu.name:<34} {t:10.1f}")


if __name__ == "__main__":
    main()
