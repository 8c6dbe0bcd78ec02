"""Helpers to drive built FMUs through fmpy's FMU2Slave in the tests (no assertions here)."""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
import sys
import tempfile
import textwrap
from ctypes import byref
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

try:
    import fmpy.logging as fmpy_logging
except ImportError:  # pragma: no cover - older fmpy
    fmpy_logging = None

#: Every logger callback ever registered stays alive: fmpy's C logger proxy keeps one static
#: pointer to the most recently registered Python logger, so freeing one would leave it dangling.
_CALLBACKS: list = []

STATUS = {0: "ok", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}


class Extracted:
    """An FMU extracted once; hands out instances with a recording logger."""

    def __init__(self, fmu: Path) -> None:
        self.fmu = Path(fmu)
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), tempfile.mkdtemp(prefix="rcs_fmu_"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}

    def names(self, port: str, size: int | None) -> list[str]:
        return [port] if size is None else [f"{port}[{i + 1}]" for i in range(size)]

    def instance(self, name: str = "inst", resource_uri: str | None = None) -> Instance:
        return Instance(self, name, resource_uri)

    def cleanup(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)


class Instance:
    """One FMU2Slave instance whose log messages are kept in ``self.messages``."""

    def __init__(self, ex: Extracted, name: str, resource_uri: str | None) -> None:
        self.ex = ex
        self.messages: list[tuple[str, str, str]] = []
        self.slave = FMU2Slave(
            guid=ex.md.guid,
            unzipDirectory=ex.dir,
            modelIdentifier=ex.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        callbacks = fmi2CallbackFunctions()

        def logger(env, inst, status, category, message):
            self.messages.append(
                (STATUS.get(status, str(status)), (category or b"").decode(), message.decode())
            )

        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = defaultCallbacks.allocateMemory
        callbacks.freeMemory = defaultCallbacks.freeMemory
        if fmpy_logging is not None:  # formats the variadic message in C
            fmpy_logging.addLoggerProxy(byref(callbacks))
        self._callbacks = callbacks
        _CALLBACKS.append(callbacks)
        if resource_uri is None:
            self.slave.instantiate(callbacks=callbacks, loggingOn=True)
        else:
            self.slave.callbacks = callbacks
            self.slave.component = self.slave.fmi2Instantiate(
                name.encode(),
                1,
                ex.md.guid.encode(),
                resource_uri.encode(),
                byref(callbacks),
                False,
                True,
            )
            if not self.slave.component:
                raise RuntimeError(f"fmi2Instantiate returned NULL for {resource_uri!r}")

    def vrs(self, names: list[str]) -> list[int]:
        return [self.ex.vr[n] for n in names]

    def set(self, values: dict[str, float]) -> None:
        reals = {k: v for k, v in values.items() if self.ex.var[k].type == "Real"}
        ints = {k: v for k, v in values.items() if self.ex.var[k].type == "Integer"}
        strs = {k: v for k, v in values.items() if self.ex.var[k].type == "String"}
        if reals:
            self.slave.setReal(self.vrs(list(reals)), list(reals.values()))
        if ints:
            self.slave.setInteger(self.vrs(list(ints)), [int(v) for v in ints.values()])
        if strs:
            self.slave.setString(self.vrs(list(strs)), list(strs.values()))

    def get(self, names: list[str]) -> list[float]:
        return self.slave.getReal(self.vrs(names))

    def init(self, params: dict | None = None, t0: float = 0.0) -> None:
        self.slave.setupExperiment(startTime=t0)
        self.slave.enterInitializationMode()
        if params:
            self.set(params)
        self.slave.exitInitializationMode()

    def init_status(self, params: dict | None = None, t0: float = 0.0) -> str:
        """:meth:`init`, returning the status name of ``exitInitializationMode``."""
        self.slave.setupExperiment(startTime=t0)
        self.slave.enterInitializationMode()
        if params:
            self.set(params)
        try:
            self.slave.exitInitializationMode()
            return "ok"
        except FMICallException as exc:
            return STATUS.get(exc.status, str(exc.status))

    def step(self, t: float, h: float) -> str:
        """``doStep``; returns the status name instead of raising."""
        try:
            self.slave.doStep(t, h)
            return "ok"
        except FMICallException as exc:
            return STATUS.get(exc.status, str(exc.status))

    def free(self) -> None:
        with contextlib.suppress(FMICallException):
            self.slave.terminate()
        self.slave.freeInstance()


_LIBCOSIM = textwrap.dedent(
    """
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    fmu, inputs, outputs, steps, h_ns = json.loads(sys.argv[1])
    ex = CosimExecution.from_step_size(step_size=h_ns)
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu, instance_name="i"))
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    for name, value in inputs.items():
        ex.real_initial_value(idx, vr[name], value)
    assert ex.step(steps)
    print("RESULT", json.dumps(obs.last_real_values(idx, [vr[n] for n in outputs])))
    """
)


def run_libcosim(
    fmu,
    inputs: dict,
    outputs: list[str],
    steps: int,
    h: float,
    cwd,
    env: dict[str, str] | None = None,
) -> list[float]:
    """Step ``fmu`` ``steps`` times by ``h`` [s] in libcosim (libcosimpy's C++ engine) in a
    subprocess, with ``inputs`` as initial values; return the last values of ``outputs``."""
    arg = json.dumps([str(fmu), inputs, outputs, steps, round(h * 1e9)])
    proc = subprocess.run(
        [sys.executable, "-c", _LIBCOSIM, arg],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert result, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(result[-1][len("RESULT ") :])


def compile_exit_host(exe: Path) -> Path:
    """Compile the C host ``tests/fmus/exit_host.c`` (it includes ``fmus/native/rcs_host.h``)."""
    from fmus.native import build

    cmd = [build.compiler(), "-Wall", "-Wextra", "-Werror", "-O1", "-I", str(build.fmi_headers())]
    cmd += ["-I", str(build.HERE), str(Path(__file__).with_name("exit_host.c")), "-o", str(exe)]
    proc = subprocess.run([*cmd, "-ldl"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return exe
