"""Benchmark: the master's own overhead per FMU step, against fmpy.simulate_fmu, in one run.

Cases, each one FMU recorded at every step:

- **C, Real**: the C test FMU ``Feedthrough`` (tests/cosim/c_fmus.py), recording ``r_out``;
- **C, mixed types**: the same FMU, recording ``r_out``, ``i_out``, ``b_out`` and ``e_out``
  (Real, Integer, Boolean, Enumeration);
- **C, mixed, fed back**: as before, and ``r_out -> r``, ``i_out -> i``, ``b_out -> b``
  connected (``feedthrough = false``): the master also sets inputs, which simulate_fmu does
  not do, so its ratio there compares unequal work;
- **pythonfmu, Real**: a trivial pythonfmu FMU (``y <- u`` in doStep), recording ``y``.

For each: ``raw`` = the unavoidable FMU calls per step of the master (fmi2DoStep and one
fmi2Get/fmi2Set per type, in a bare loop of ctypes calls); ``master`` = ``cosim.engine.master.run``;
``fmpy`` = ``fmpy.simulate_fmu`` (co-simulation, output every step, the same variables).
Overhead = time - raw. Per-step figures
are slopes between two run lengths (set-up costs cancel), best of 5 interleaved repeats of CPU
time (``time.process_time``). Run:  .venv/bin/python bench/bench_master.py [N]
"""

from __future__ import annotations

import ctypes
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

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

H = 1e-3


def build_python(tmp: Path) -> Path:
    from pythonfmu.builder import FmuBuilder

    script = tmp / "Echo.py"
    script.write_text(textwrap.dedent(SCRIPT))
    return Path(FmuBuilder.build_FMU(script, dest=tmp))


class Case:
    """One benchmark case: an FMU, its feedback connections and recorded variables."""

    def __init__(self, label: str, fmu: Path, conns: list[tuple[str, str]], record: list[str]):
        self.label, self.fmu, self.conns, self.record = label, fmu, conns, record
        import fmpy

        md = fmpy.read_model_description(str(fmu))
        self.md = md
        self.var = {v.name: v for v in md.modelVariables}

    def raw(self, tmp: Path, n: int) -> float:
        import fmpy
        from fmpy.fmi2 import FMU2Slave

        unzip = fmpy.extract(str(self.fmu), unzipdir=tempfile.mkdtemp(dir=tmp))
        s = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName="raw",
        )
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        c, dll = s.component, s.dll
        calls = []
        kinds = {
            "Real": (ctypes.c_double, "Real"),
            "Integer": (ctypes.c_int, "Integer"),
            "Enumeration": (ctypes.c_int, "Integer"),
            "Boolean": (ctypes.c_int, "Boolean"),
        }
        for y, u in self.conns:
            ct, f = kinds[self.var[y].type]
            buf = (ct * 1)()
            calls.append(
                (getattr(dll, f"fmi2Get{f}"), (ctypes.c_uint * 1)(self.var[y].valueReference), buf)
            )
            calls.append(
                (getattr(dll, f"fmi2Set{f}"), (ctypes.c_uint * 1)(self.var[u].valueReference), buf)
            )
        connected = {y for y, _ in self.conns}
        by_kind: dict[str, list[int]] = {}
        for y in self.record:  # one get per kind, as the master groups them
            if y not in connected:
                by_kind.setdefault(kinds[self.var[y].type][1], []).append(
                    self.var[y].valueReference
                )
        for f, vrs in by_kind.items():
            ct = ctypes.c_double if f == "Real" else ctypes.c_int
            calls.append(
                (getattr(dll, f"fmi2Get{f}"), (ctypes.c_uint * len(vrs))(*vrs), (ct * len(vrs))())
            )
        do = dll.fmi2DoStep
        t0 = time.process_time()
        for k in range(n):
            do(c, k * H, H, 1)
            for f, vr, buf in calls:
                f(c, vr, len(vr), buf)
        dt = time.process_time() - t0
        s.terminate()
        s.freeInstance()
        return dt

    def master(self, tmp: Path, n: int) -> float:
        from cosim.config.validate import load_and_validate
        from cosim.engine.master import run

        conns = ", ".join(f'"m.{y} -> m.{u}"' for y, u in self.conns)
        rec = ", ".join(f'"m.{y}"' for y in self.record)
        cfg = tmp / f"bench_{self.fmu.stem}_{n}.toml"
        cfg.write_text(
            f"connections = [{conns}]\n[simulation]\nstop = {n * H}\nstep = {H}\n"
            f'[instances.m]\nfmu = "{self.fmu}"\nfeedthrough = false\n'
            f"[outputs]\nvariables = [{rec}]\n"
        )
        system = load_and_validate(cfg)
        t0 = time.process_time()
        r = run(system)
        dt = time.process_time() - t0
        assert r.ok, r.error
        assert len(r.times) == n + 1
        return dt

    def fmpy(self, tmp: Path, n: int) -> float:
        import fmpy

        t0 = time.process_time()
        fmpy.simulate_fmu(
            str(self.fmu),
            start_time=0.0,
            stop_time=n * H,
            step_size=H,
            output_interval=H,
            fmi_type="CoSimulation",
            output=self.record,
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
    from tests.cosim.c_fmus import build_all

    n2 = int(sys.argv[1]) if len(sys.argv) > 1 else 50_000
    n1 = n2 // 5
    us = 1e6
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        c = build_all()["Feedthrough"]
        mixed = ["r_out", "i_out", "b_out", "e_out"]
        cases = [
            Case("C FMU, Real", c, [], ["r_out"]),
            Case("C FMU, mixed types", c, [], mixed),
            Case("C, mixed, fed back", c, [("r_out", "r"), ("i_out", "i"), ("b_out", "b")], mixed),
            Case("pythonfmu, Real", build_python(tmp), [], ["y"]),
        ]
        print(f"steps per run: {n1} and {n2} (per-step = slope), recording every step")
        print(
            f"{'case':20s} {'raw':>8s} {'master':>8s} {'(ovh)':>7s} {'fmpy':>8s} {'(ovh)':>7s}"
            f" {'fmpy/master':>11s}  [us/step]"
        )
        for case in cases:
            raw = slope(lambda n, c=case: c.raw(tmp, n), n1, n2)
            mas = slope(lambda n, c=case: c.master(tmp, n), n1, n2)
            fm = slope(lambda n, c=case: c.fmpy(tmp, n), n1, n2)
            print(
                f"{case.label:20s} {raw * us:8.2f} {mas * us:8.2f} {(mas - raw) * us:7.2f} "
                f"{fm * us:8.2f} {(fm - raw) * us:7.2f} {fm / mas:11.2f}"
            )
    print("ratio: simulate_fmu's time per step / the master's (1.5: fmpy takes half as long "
          "again); overhead: the master's time per step beyond the FMUs' own calls (3 us: a "
          "1 kHz loop spends 0.3 % of its budget there)")


if __name__ == "__main__":
    main()
