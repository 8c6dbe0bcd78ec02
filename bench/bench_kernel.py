"""Benchmark: µs per macro step of the stepping kernel against the Python loop and other hosts.

    .venv/bin/python bench/bench_kernel.py [--steps 100000] [--repeat 3] [--hri-steps 5000]

Two cases on the small C FMUs of tests/cosim/fmu_c (built here with gcc), 1 ms steps, every
step recorded:

- one FMU: the Van der Pol oscillator (x1, x2 recorded);
- a three-FMU chain: Van der Pol -> feedthrough -> feedthrough (x1, x2 and both outputs
  recorded), Gauss-Seidel.

Hosts: robocosim through the kernel and through the Python loop; ``fmpy.simulate_fmu`` (one FMU
only: it runs no connections); libcosim (libcosimpy, a time-series observer on every recorded
variable) and the Ecos engine (ecospy, a CSV writer of every recorded variable) when installed.
Every host runs in its own process. A figure is the slope between a run of ``steps`` and one of
``steps / 5`` steps, each the best of ``repeat`` runs, so loading and instantiating cancel; the
FMUs' own C work per step (a bare C loop over the same calls, fmus/native/harness-like, timed in
the kernel process) is printed beside it.

Second, the cost of two protections on the chain, measured in this process with the variants
interleaved (so the ratios come from one run): the non-finite check of every Real read (the
kernel's and the Python loop's per-step time with and without it, ``allow_non_finite``), and
the progress record a supervised ``robocosim run`` writes before every FMI call
(:mod:`cosim.engine.progress`; with and without it). CPU time of this process, so that the other
processes of a busy machine count less.

Third, configs/hri_kr5_1ms.toml with every FMU native where one exists (plant, trajectory
controller, human, disturbance; the IOIC stays a Python FMU): the wall time per macro step
through the kernel and through the Python loop, the time of the FMI calls alone (the kernel's
macro step with the same calls, so its difference to the kernel run is the master's own share),
and that share. Build the FMUs first (``make fmus``).

Fourth, FMI 2.0 against FMI 3.0 on the same models: configs/hri_kr5_native.toml (the five
native FMUs) and configs/hri_kr5_fmi3.toml (their FMI 3.0 versions in build/fmus/fmi3), per
macro step through the kernel and the Python loop, measured in the same run
(``--fmi3-only`` for these alone).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

H = 1e-3
ONE = ["vdp.x1", "vdp.x2"]
CHAIN = ["vdp.x1", "vdp.x2", "a.y", "b.y"]


def config(folder: Path, fmus: dict[str, Path], case: str, steps: int) -> Path:
    if case == "one":
        text = f"""
[simulation]
stop = {steps * H}
step = {H}
[instances.vdp]
fmu = "{fmus["VanDerPol"]}"
[outputs]
variables = {json.dumps(ONE)}
"""
    else:
        text = f"""
connections = ["vdp.x1 -> a.u", "a.y -> b.u"]
[simulation]
stop = {steps * H}
step = {H}
algorithm = "gauss-seidel"
[instances.vdp]
fmu = "{fmus["VanDerPol"]}"
[instances.a]
fmu = "{fmus["Feedthrough"]}"
[instances.b]
fmu = "{fmus["Feedthrough"]}"
[outputs]
variables = {json.dumps(CHAIN)}
"""
    path = folder / f"{case}_{steps}.toml"
    path.write_text(text)
    return path


# Each host's timing runs in a fresh interpreter: ``run(case, steps) -> seconds``.
HOSTS = {
    "robocosim kernel": """
from cosim.engine.master import Master
from cosim.config.validate import load_and_validate
def run(case, steps):
    m = Master(load_and_validate(cfg(case, steps)))
    m.kernel = True
    t0 = time.perf_counter(); r = m.run(); dt = time.perf_counter() - t0
    assert r.ok and m.stepping == "kernel", (r.error, m.stepping)
    assert len(r.times) == steps + 1
    return dt
""",
    "robocosim Python loop": """
from cosim.engine.master import Master
from cosim.config.validate import load_and_validate
def run(case, steps):
    m = Master(load_and_validate(cfg(case, steps)))
    m.kernel = False
    t0 = time.perf_counter(); r = m.run(); dt = time.perf_counter() - t0
    assert r.ok and m.stepping == "python", r.error
    return dt
""",
    "fmpy.simulate_fmu": """
import fmpy
def run(case, steps):
    if case != "one":
        return None
    t0 = time.perf_counter()
    r = fmpy.simulate_fmu(fmus["VanDerPol"], stop_time=steps * H, output_interval=H,
                          step_size=H, fmi_type="CoSimulation", output=["x1", "x2"])
    dt = time.perf_counter() - t0
    assert len(r) == steps + 1
    return dt
""",
    "libcosim (libcosimpy)": """
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
def run(case, steps):
    ex = CosimExecution.from_step_size(step_size=round(H * 1e9))
    names = {"vdp": "VanDerPol"} if case == "one" else {"vdp": "VanDerPol", "a": "Feedthrough",
                                                         "b": "Feedthrough"}
    idx, vr = {}, {}
    for inst, model in names.items():
        idx[inst] = ex.add_local_slave(CosimLocalSlave(fmu_path=fmus[model], instance_name=inst))
        vr[inst] = {v.name.decode(): v.reference for v in ex.slave_variables(idx[inst])}
    if case != "one":
        ex.connect_real_variables(idx["vdp"], vr["vdp"]["x1"], idx["a"], vr["a"]["u"])
        ex.connect_real_variables(idx["a"], vr["a"]["y"], idx["b"], vr["b"]["u"])
    obs = CosimObserver.create_time_series(buffer_size=steps + 10)
    ex.add_observer(observer=obs)
    for name in (ONE if case == "one" else CHAIN):
        inst, var = name.split(".")
        obs.start_time_series(idx[inst], vr[inst][var], CosimVariableType.REAL)
    t0 = time.perf_counter()
    assert ex.step(steps)
    return time.perf_counter() - t0
""",
    "Ecos engine (ecospy)": """
import ctypes, glob
for lib in glob.glob(sys.prefix + "/lib/libtbb.so.12"):  # the tbb wheel's library
    ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
from ecospy import EcosSimulation, EcosSimulationStructure
def run(case, steps):
    ss = EcosSimulationStructure()
    ss.add_model("vdp", fmus["VanDerPol"])
    if case != "one":
        ss.add_model("a", fmus["Feedthrough"])
        ss.add_model("b", fmus["Feedthrough"])
        ss.make_real_connection("vdp::x1", "a::u")
        ss.make_real_connection("a::y", "b::u")
    sim = EcosSimulation(structure=ss, step_size=H)
    ids = [n.replace(".", "::") for n in (ONE if case == "one" else CHAIN)]
    sim.add_csv_writer(f"{folder}/ecos_{case}_{steps}.csv", identifiers=ids)
    t0 = time.perf_counter()
    sim.init()
    sim.step(steps)
    dt = time.perf_counter() - t0
    sim.terminate()
    return dt
""",
}

PRELUDE = """
import json, sys, time
sys.path.insert(0, {root!r})
from pathlib import Path
from bench.bench_kernel import config, H, ONE, CHAIN
fmus = {fmus!r}
folder = Path({folder!r})
def cfg(case, steps):
    return config(folder, {{k: Path(v) for k, v in fmus.items()}}, case, steps)
"""

MAIN = """
steps, repeat = {steps}, {repeat}
out = {{}}
for case in ("one", "chain"):
    small, big = [], []
    for _ in range(repeat):  # interleaved: load from other processes hits both alike
        small.append(run(case, steps // 5))
        big.append(run(case, steps))
    if None in big:
        continue
    out[case] = (min(big) - min(small)) / (steps - steps // 5)
print("RESULT " + json.dumps(out))
"""


def host_figures(name: str, code: str, fmus: dict[str, Path], folder: Path, steps: int,
                 repeat: int) -> dict[str, float] | str:  # fmt: skip
    """Seconds per macro step by case, or why the host did not run."""
    src = PRELUDE.format(root=str(ROOT), fmus={k: str(v) for k, v in fmus.items()},
                         folder=str(folder)) + textwrap.dedent(code) + MAIN.format(
        steps=steps, repeat=repeat)  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, cwd=ROOT)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode or not lines:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return f"not run: {last[:100]}"
    return json.loads(lines[-1][7:])


def fmu_work(fmus: dict[str, Path], steps: int) -> dict[str, float]:
    """The FMI calls of each case's macro step alone: the kernel's interpreter over a plan with
    no recording, timed per step (a lower bound for any host making those calls)."""
    from cosim.config.validate import load_and_validate
    from cosim.engine import kernel
    from cosim.engine.master import Master

    out = {}
    with tempfile.TemporaryDirectory() as d:
        for case in ("one", "chain"):
            m = Master(load_and_validate(config(Path(d), fmus, case, steps)))
            ex = m.execution
            m.recorder.started(m.system, ex)
            ex.start()
            try:
                plan = kernel.Plan(m, m.schedule(m.system.config.simulation.algorithm),
                                   kernel.library(), record=False)  # fmt: skip
                best = float("inf")
                for _ in range(3):
                    t0 = time.perf_counter()
                    plan.lib.rk_run(plan._plan, plan._state, 0, steps, 0)
                    best = min(best, time.perf_counter() - t0)
                out[case] = best / steps
            finally:
                ex.stop()
    return out


def hri_config(folder: Path, steps: int) -> Path | None:
    """configs/hri_kr5_1ms.toml for ``steps`` macro steps with the native FMUs, every step
    recorded; ``None`` when the native FMUs are not built."""
    import tomllib

    import tomli_w

    fmu_dir = ROOT / "build" / "fmus"
    native = {"plant": "RobotPlantNative", "ntsm": "TrajectoryControllerNative",
              "human": "HumanNative", "disturbance": "JointDisturbanceNative"}  # fmt: skip
    if not all((fmu_dir / f"{m}.fmu").is_file() for m in native.values()):
        return None
    data = tomllib.loads((ROOT / "configs" / "hri_kr5_1ms.toml").read_text())
    for name, model in native.items():
        data["instances"][name]["fmu"] = str(fmu_dir / f"{model}.fmu")
    for inst in data["instances"].values():
        p = Path(inst["fmu"])
        inst["fmu"] = str(p if p.is_absolute() else (ROOT / "configs" / p).resolve())
    data["simulation"]["stop"] = steps * data["simulation"]["step"]
    data["outputs"].pop("interval", None)  # every step recorded
    data.pop("plots", None)
    cfg = folder / f"hri_native_{steps}.toml"
    cfg.write_text(tomli_w.dumps(data))
    return cfg


def hri(steps: int, repeat: int) -> dict[str, float] | None:
    """Seconds per macro step of the HRI scenario with native FMUs: the kernel and the Python
    loop (slopes between ``steps / 5`` and ``steps``); over the same macro steps ``steps / 5 ..
    steps``, the schedule's FMI calls alone (``calls``: the kernel over a plan without
    recording) and one C block with recording (``c_block``: the recorder's FMI reads and row
    copies added, no Python in between). CPU times of this process, best of ``repeat``."""
    from cosim.config.validate import load_and_validate
    from cosim.engine import kernel
    from cosim.engine.master import Master

    clock = time.process_time  # CPU time of this process (FMUs included): less load noise
    n1 = steps // 5
    best: dict[tuple[str, int], float] = {}

    def keep(key: tuple[str, int], dt: float) -> None:
        best[key] = min(best.get(key, float("inf")), dt)

    with tempfile.TemporaryDirectory() as d:
        cfgs = {n: hri_config(Path(d), n) for n in (n1, steps)}
        if None in cfgs.values():
            return None
        for _ in range(repeat):  # interleaved, so load from other processes hits all alike
            for label, use in (("kernel", True), ("python", False)):
                for n, cfg in cfgs.items():
                    m = Master(load_and_validate(cfg))
                    m.kernel = use
                    t0 = clock()
                    r = m.run()
                    keep((label, n), clock() - t0)
                    assert r.ok, r.error
            for label, record in (("calls", False), ("c_block", True)):
                m = Master(load_and_validate(cfgs[steps]))
                m.recorder.started(m.system, m.execution)
                m.execution.start()
                try:
                    plan = kernel.Plan(m, m.schedule(m.system.config.simulation.algorithm),
                                       kernel.library(), record=record)  # fmt: skip
                    plan.lib.rk_run(plan._plan, plan._state, 0, n1, 0)
                    t0 = clock()  # the same macro steps as the slopes
                    plan.lib.rk_run(plan._plan, plan._state, n1, steps, 0)
                    keep((label, steps), clock() - t0)
                finally:
                    m.execution.stop()
    out = {lb: (best[(lb, steps)] - best[(lb, n1)]) / (steps - n1) for lb in ("kernel", "python")}
    for lb in ("calls", "c_block"):
        out[lb] = best[(lb, steps)] / (steps - n1)
    return out


def fmi_versions(steps: int, repeat: int) -> dict[str, dict[str, float]] | None:
    """Seconds per macro step of configs/hri_kr5_native.toml (the five native FMUs, FMI 2.0)
    and configs/hri_kr5_fmi3.toml (their FMI 3.0 versions, the same compiled models), every
    step recorded, through the kernel and through the Python loop: slopes between ``steps / 5``
    and ``steps``, CPU time of this process, best of ``repeat`` (runs interleaved); ``None``
    when build/fmus/fmi3 is not built."""
    import tomllib

    import tomli_w

    from cosim.config.validate import load_and_validate
    from cosim.engine.master import Master

    configs = {"FMI 2.0": "hri_kr5_native.toml", "FMI 3.0": "hri_kr5_fmi3.toml"}
    if not (ROOT / "build" / "fmus" / "fmi3" / "RobotPlantNative.fmu").is_file():
        return None
    clock = time.process_time
    n1 = steps // 5
    best: dict[tuple[str, str, int], float] = {}
    with tempfile.TemporaryDirectory() as d:
        cfgs = {}
        for version, name in configs.items():
            data = tomllib.loads((ROOT / "configs" / name).read_text())
            for inst in data["instances"].values():
                inst["fmu"] = str((ROOT / "configs" / inst["fmu"]).resolve())
            data["outputs"].pop("interval", None)  # every step recorded
            data.pop("plots", None)
            for n in (n1, steps):
                data["simulation"]["stop"] = n * data["simulation"]["step"]
                cfgs[(version, n)] = Path(d) / f"{version[-3:]}_{n}.toml"
                cfgs[(version, n)].write_text(tomli_w.dumps(data))
        for _ in range(repeat):
            for (version, n), cfg in cfgs.items():
                for label, use in (("kernel", True), ("python", False)):
                    m = Master(load_and_validate(cfg))
                    m.kernel = use
                    t0 = clock()
                    r = m.run()
                    dt = clock() - t0
                    assert r.ok and m.stepping == label, (r.error, m.stepping)
                    key = (version, label, n)
                    best[key] = min(best.get(key, float("inf")), dt)
    return {
        version: {
            lb: (best[(version, lb, steps)] - best[(version, lb, n1)]) / (steps - n1)
            for lb in ("kernel", "python")
        }
        for version in configs
    }


def report_fmi_versions(args: argparse.Namespace) -> None:
    us = 1e6
    f = fmi_versions(args.fmi3_steps, args.repeat)
    if f is None:
        print("FMI 3.0: build/fmus/fmi3 not built (make fmus)")
        return
    print(f"FMI 2.0 vs FMI 3.0, the five native FMUs of hri_kr5 (10 ms steps), slope of "
          f"{args.fmi3_steps // 5} and {args.fmi3_steps} steps, CPU time, best of "
          f"{args.repeat}, every step recorded (µs per macro step):")  # fmt: skip
    print(f"{'':<10}{'kernel':>10}{'Python loop':>14}")
    for version, fig in f.items():
        print(f"{version:<10}{fig['kernel'] * us:>10.1f}{fig['python'] * us:>14.1f}")
    k = f["FMI 3.0"]["kernel"] / f["FMI 2.0"]["kernel"]
    py = f["FMI 3.0"]["python"] / f["FMI 2.0"]["python"]
    print(f"  FMI 3.0 / FMI 2.0: kernel {k:.2f}x, Python loop {py:.2f}x")


def overheads(fmus: dict[str, Path], folder: Path, steps: int, repeat: int) -> dict:
    """Seconds per macro step of the chain per (path, variant): "base" (as a run does it
    in process: non-finite check on, no progress record), "unchecked" (check off) and
    "recorded" (check on and the progress record of a supervised run)."""
    from cosim.config.validate import load_and_validate
    from cosim.engine.master import Master
    from cosim.engine.progress import Progress

    def once(path: str, variant: str, n: int) -> float:
        system = load_and_validate(config(folder, fmus, "chain", n))
        m = Master(system, progress=Progress() if variant == "recorded" else None)
        m.kernel = path == "kernel"
        if variant == "unchecked":
            m.allow_non_finite = m.execution.allow_non_finite = True
        t0 = time.process_time()  # CPU time: other processes on the machine count less
        r = m.run()
        dt = time.process_time() - t0
        assert r.ok and m.stepping == path, (r.error, m.stepping)
        return dt

    best: dict[tuple[str, str, int], float] = {}
    variants = [(p, v) for p in ("kernel", "python") for v in ("base", "unchecked", "recorded")]
    for _ in range(repeat):
        for path, variant in variants:
            for n in (steps // 5, steps):
                dt = once(path, variant, n)
                key = (path, variant, n)
                best[key] = min(best.get(key, dt), dt)
    return {
        (p, v): (best[(p, v, steps)] - best[(p, v, steps // 5)]) / (steps - steps // 5)
        for p, v in variants
    }


def report_overheads(fig: dict, steps: int, repeat: int) -> None:
    us = 1e6
    print(f"protections on the 3-FMU chain, CPU time, slope of {steps // 5} and {steps} steps, "
          f"best of {repeat}, variants interleaved in one process:")  # fmt: skip
    for path in ("kernel", "python"):
        base, unchecked, recorded = (fig[(path, v)] for v in ("base", "unchecked", "recorded"))
        check, record = base - unchecked, recorded - base
        print(f"  {path:<7} {base * us:.3f} µs/step; non-finite check {check * us:+.3f} µs/step "
              f"({100 * check / unchecked:+.1f} % of the step without it); progress record "
              f"{record * us:+.3f} µs/step ({100 * record / base:+.1f} %)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--hri-steps", type=int, default=5000)
    ap.add_argument("--hri-only", action="store_true", help="only the HRI figures")
    ap.add_argument("--fmi3-steps", type=int, default=2000)
    ap.add_argument("--fmi3-only", action="store_true", help="only the FMI 2.0 / 3.0 figures")
    ap.add_argument("--protections-only", action="store_true",
                    help="only the cost of the non-finite check and the progress record")
    args = ap.parse_args()
    from cosim.engine import kernel
    from tests.cosim.c_fmus import build_all

    if kernel.library() is None:
        sys.exit("no compiled kernel (gcc missing?): nothing to compare")
    us = 1e6
    if args.hri_only:
        report_hri(args)
        return
    if args.fmi3_only:
        report_fmi_versions(args)
        return
    if args.protections_only:
        with tempfile.TemporaryDirectory() as d:
            costs = overheads(build_all("small_fmu"), Path(d), args.steps, args.repeat)
        report_overheads(costs, args.steps, args.repeat)
        return
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        fmus = build_all("small_fmu")
        work = fmu_work(fmus, args.steps)
        rows = {name: host_figures(name, code, fmus, folder, args.steps, args.repeat)
                for name, code in HOSTS.items()}  # fmt: skip
        costs = overheads(fmus, folder, args.steps, args.repeat)
    print(f"µs per macro step, 1 ms steps, every step recorded; slope of {args.steps // 5} and "
          f"{args.steps} steps, best of {args.repeat}")  # fmt: skip
    print(f"{'host':<24}{'one FMU':>10}{'3-FMU chain':>14}")
    print(f"{'(FMI calls alone)':<24}{work['one'] * us:>10.2f}{work['chain'] * us:>14.2f}")
    for name, fig in rows.items():
        if isinstance(fig, str):
            print(f"{name:<24}  {fig}")
            continue
        one = f"{fig['one'] * us:.2f}" if "one" in fig else "—"
        chain = f"{fig['chain'] * us:.2f}" if "chain" in fig else "—"
        print(f"{name:<24}{one:>10}{chain:>14}")
    k = rows["robocosim kernel"]
    if isinstance(k, dict):
        for name, fig in rows.items():
            if name != "robocosim kernel" and isinstance(fig, dict):
                ratios = [f"{c}: {fig[c] / k[c]:.2f}x" for c in ("one", "chain") if c in fig]
                print(f"  {name} / kernel: {', '.join(ratios)}")
    report_overheads(costs, args.steps, args.repeat)
    report_hri(args)
    report_fmi_versions(args)


def report_hri(args: argparse.Namespace) -> None:
    us = 1e6
    h = hri(args.hri_steps, args.repeat)
    if h is None:
        print("HRI: native FMUs not built (make fmus)")
        return
    share = (h["kernel"] - h["calls"]) / h["kernel"]
    print(f"HRI hri_kr5_1ms, native plant/ntsm/human/disturbance, slope of "
          f"{args.hri_steps // 5} and "
          f"{args.hri_steps} steps, CPU time, best of {args.repeat}, every step "
          f"recorded: kernel {h['kernel'] * us:.1f} µs/step, Python loop "
          f"{h['python'] * us:.1f} µs/step, FMI calls alone {h['calls'] * us:.1f} µs/step, "
          f"one C block with recording {h['c_block'] * us:.1f} µs/step; "
          f"master's own share with the kernel {100 * share:.1f} % "
          f"(Python loop {100 * (h['python'] - h['calls']) / h['python']:.1f} %)")  # fmt: skip


if __name__ == "__main__":
    main()
