"""Benchmark: the master's own overhead per FMU step, against fmpy.simulate_fmu.

One trivial pythonfmu FMU (y <- u in doStep), its output fed back to its input, run for N steps:

- raw:       the unavoidable FMU calls per step (fmi2DoStep + fmi2GetReal + fmi2SetReal) in a bare
             loop of ctypes calls;
- master:    ``cosim.master.run`` per macro step, recording every step and recording only at the
             end; its overhead = master - raw;
- fmpy:      ``fmpy.simulate_fmu`` (co-simulation, recording every step) per step.

Per-step figures are slopes between two run lengths, so set-up costs (extract, instantiate,
first call) cancel; times are this process's CPU time (``time.process_time``), so other load on
a shared machine disturbs them less than wall time would. A fourth figure runs the master on a
null mock component (three no-op Python calls per step): an upper bound of the master's own
cost that no FMU noise hides. Run:  .venv/bin/python bench/bench_master.py [N]
"""

from __future__ import annotations

import ctypes
import sys
import tempfile
import textwrap
import time
from pathlib import Path

SCRIPT = """
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Echo(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.u + 1e-9
        return True
"""


def build(tmp: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    script = tmp / "Echo.py"
    script.write_text(textwrap.dedent(SCRIPT))
    return Path(FmuBuilder.build_FMU(script, dest=tmp))


def raw_loop(fmu: Path, n: int) -> float:
    import fmpy
    from fmpy.fmi2 import FMU2Slave

    md = fmpy.read_model_description(str(fmu))
    unzip = fmpy.extract(str(fmu), unzipdir=tempfile.mkdtemp(dir=fmu.parent))
    s = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="raw",
    )
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    c, dll = s.component, s.dll
    do, get, put = dll.fmi2DoStep, dll.fmi2GetReal, dll.fmi2SetReal
    vy, vu = (ctypes.c_uint * 1)(1), (ctypes.c_uint * 1)(0)
    buf = (ctypes.c_double * 1)()
    h = 1e-3
    t0 = time.process_time()
    for k in range(n):
        do(c, k * h, h, 1)
        get(c, vy, 1, buf)
        put(c, vu, 1, buf)
    dt = time.process_time() - t0
    s.terminate()
    s.freeInstance()
    return dt


def master_run(fmu: Path, tmp: Path, n: int, every_step: bool) -> float:
    from cosim.master import run
    from cosim.validate import load_and_validate

    interval = "" if every_step else f"interval = {n * 1e-3}"
    cfg = tmp / f"bench_{n}_{every_step}.toml"
    cfg.write_text(
        f'connections = ["echo.y -> echo.u"]\n[simulation]\nstop = {n * 1e-3}\nstep = 1e-3\n'
        f'[instances.echo]\nfmu = "{fmu}"\nfeedthrough = false\n[outputs]\n{interval}\n'
    )
    system = load_and_validate(cfg)
    t0 = time.process_time()
    r = run(system)
    dt = time.process_time() - t0
    assert r.ok, r.error
    return dt


def null_run(n: int) -> float:
    from cosim.master import run
    from cosim.mock import MockComponent, mock_system

    m = MockComponent("Null", inputs={"u": 0.0}, outputs={"y": 0.0})
    m.do_step = lambda t, h, flag: 0
    m.get_real = m.set_real = lambda vr, n, values: 0
    system = mock_system({"m": m}, ["m.y -> m.u"], stop=n * 1e-3, step=1e-3, interval=n * 1e-3)
    t0 = time.process_time()
    r = run(system, {"m": m})
    dt = time.process_time() - t0
    assert r.ok, r.error
    return dt


def fmpy_run(fmu: Path, n: int) -> float:
    import fmpy

    t0 = time.process_time()
    fmpy.simulate_fmu(
        str(fmu),
        start_time=0.0,
        stop_time=n * 1e-3,
        output_interval=1e-3,
        fmi_type="CoSimulation",
        output=["y"],
    )
    return time.process_time() - t0


def slope(f, n1: int, n2: int, repeats: int = 5) -> float:
    """Seconds per step: best-of-repeats difference between n2 and n1 steps."""
    a, b = [], []
    for _ in range(repeats):  # interleaved, so load from other processes hits both alike
        a.append(f(n1))
        b.append(f(n2))
    return (min(b) - min(a)) / (n2 - n1)


def main() -> None:
    n2 = int(sys.argv[1]) if len(sys.argv) > 1 else 50_000
    n1 = n2 // 5
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        fmu = build(tmp)
        raw = slope(lambda n: raw_loop(fmu, n), n1, n2)
        m_all = slope(lambda n: master_run(fmu, tmp, n, True), n1, n2)
        m_end = slope(lambda n: master_run(fmu, tmp, n, False), n1, n2)
        fm = slope(lambda n: fmpy_run(fmu, n), n1, n2)
        null = slope(null_run, n1, n2)
    us = 1e6
    print(f"steps per run: {n1} and {n2} (per-step = slope), trivial pythonfmu FMU")
    print(f"raw FMU calls (doStep+getReal+setReal): {raw * us:7.2f} us/step")
    print(
        f"master, recording every step:          {m_all * us:7.2f} us/step"
        f"  (overhead {(m_all - raw) * us:5.2f} us/step)"
    )
    print(
        f"master, recording at the end only:     {m_end * us:7.2f} us/step"
        f"  (overhead {(m_end - raw) * us:5.2f} us/step)"
    )
    print(f"master on a null mock (own cost + 3 no-op Python calls): {null * us:5.2f} us/step")
    print(f"fmpy.simulate_fmu, recording every step: {fm * us:5.2f} us/step")
    print(f"ratio simulate_fmu / master (both recording every step): {fm / m_all:5.2f}")
    print(
        f"overhead ratio simulate_fmu-raw / master-raw: {(fm - raw) / max(m_all - raw, 1e-12):5.2f}"
    )


if __name__ == "__main__":
    main()
