r"""Load what can be loaded without simulating: the check behind ``robocosim validate``.

For every instance: the FMU must carry a binary for this platform
(``binaries/<platform>/<modelIdentifier><ext>``); the binary is opened, instantiated, set up,
given its parameters and start values, taken through initialization mode (entered and left, no
step), asked for each declared output once (one at a time, so a variable the binary refuses is
named), terminated and freed. Every refusal (an error status, or an error message in the FMU's
log) is reported with the FMU's own log messages, all instances being tried, so one run of
``validate`` lists every problem.

Examples
--------
The first check needs no binary to run: an archive that carries none is reported with what
it has (here a zip with only a modelDescription.xml, built in a temporary folder).

>>> import tempfile, zipfile
>>> from pathlib import Path
>>> from cosim.engine.mock import MockComponent, mock_system
>>> from cosim.config.probe import probe_instances
>>> from cosim.common.problems import Problems
>>> parts = {"clock": MockComponent("Clock", outputs={"t": 0.0})}
>>> system = mock_system(parts, [], stop=1.0, step=0.1)
>>> with tempfile.TemporaryDirectory() as tmp:
...     fmu = Path(tmp, "Clock.fmu")
...     with zipfile.ZipFile(fmu, "w") as z:
...         z.writestr("modelDescription.xml", '<fmiModelDescription fmiVersion="2.0"/>')
...     system.instances[0].config.fmu = fmu
...     p = Problems("clock.toml")
...     probe_instances(system.config, system.instances, p)
>>> print(*p.errors, sep="\n")
clock.toml: instances.clock.fmu: Clock.fmu has no binary for this platform (...) (it has no
binaries at all)
"""

from __future__ import annotations

import contextlib
import ctypes
import zipfile
from typing import Any

from cosim.common.problems import Problems
from cosim.fmi.components import FmiInstance, status_name

LOG_LINES = 5


def _binary_problem(path: Any, model_identifier: str, fmi_version: str = "2.0") -> str | None:
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    if fmi_version == "3.0":  # FMI 3.0 names platform folders by tuple: x86_64-linux
        platform = platform_tuple

    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
    except (OSError, zipfile.BadZipFile) as e:
        return f"cannot open {path.name}: {e}"
    folder = f"binaries/{platform}/"
    here = [n[len(folder) :] for n in names if n.startswith(folder) and not n.endswith("/")]
    if not here:
        others = sorted(
            {
                n.split("/")[1]
                for n in names
                if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]
            }
        )
        has = f" (it has {', '.join(others)})" if others else " (it has no binaries at all)"
        return f"{path.name} has no binary for this platform ({platform}){has}"
    want = model_identifier + sharedLibraryExtension
    if want not in here:
        return (
            f"{path.name}: binaries/{platform}/ has no {want} for the model identifier "
            f"'{model_identifier}' (it has {', '.join(sorted(here))})"
        )
    return None


def probe_instances(cfg: Any, insts: list, p: Problems) -> None:
    """Try every instance as described in the module docstring; problems go to ``p``.

    Instances whose FMU could not be read (``info is None``) or is missing are skipped: those
    were reported by the validation that made ``insts``.

    Parameters
    ----------
    cfg : Config
        The loaded config (its ``simulation`` start and stop [s] go to fmi2SetupExperiment).
    insts : list
        The resolved instances (:class:`cosim.config.validate.ResolvedInstance`), each with its
        config, static info and the ``(port, value, key)`` settings to apply.
    p : Problems
        The collector every refusal is added to, as an error keyed ``instances.<name>.fmu``
        (or the setting's own key when a value is refused).
    """
    from cosim.fmi.loader import extracted, fmu_component

    sim = cfg.simulation
    for r in insts:
        if r.info is None or not r.config.fmu.is_file():
            continue
        key = f"{r.config.key}.fmu"
        problem = _binary_problem(r.config.fmu, r.info.model_identifier, r.info.fmi_version)
        if problem:
            p.error(key, problem)
            continue
        fmi = "fmi3" if r.info.fmi_version == "3.0" else "fmi2"
        try:
            comp = fmu_component(r.name, r.info, extracted(r.config.fmu), r.config.fmu)
        except Exception as e:
            p.error(key, f"cannot load the binary of {r.config.fmu.name}: {e}")
            continue

        def refused(what: str, status: int, k: str = key, comp: FmiInstance = comp) -> None:
            lines = list(comp.log_lines)[-LOG_LINES:]
            log = ("; FMU log: " + " | ".join(lines)) if lines else ""
            p.error(k, f"{what} returned {status_name(status)}{log}")

        try:
            st = comp.instantiate()
            if st:
                if comp.instantiate_null:
                    p.error(key, f"{fmi}Instantiate returned NULL (no instance was created)")
                else:
                    refused(f"{fmi}Instantiate", st)
                continue
            if st := comp.setup_experiment(sim.start, sim.stop):
                refused("fmi2SetupExperiment", st)
            failed = False
            for port, value, vkey in r.settings:
                if (st := comp.set_value(port, value)) > 1:
                    refused(f"setting '{port.name}' = {value!r}", st, vkey)
                    failed = True
            if failed:
                continue
            if (st := comp.enter_initialization_mode()) > 1:
                refused(f"{fmi}EnterInitializationMode (with the config's values)", st)
                continue
            if (st := comp.exit_initialization_mode()) > 1:
                refused(f"{fmi}ExitInitializationMode (with the config's values)", st)
                continue
            if _refused_outputs(comp, r.info.ports("output"), key, p):
                continue
            if comp.errors_logged:  # refused without saying so in the status
                bad = [
                    x for x in comp.log_lines if x.startswith((f"[{fmi}Error]", f"[{fmi}Fatal]"))
                ]
                p.error(
                    key,
                    "initialization with the config's values logged errors: "
                    + " | ".join(bad[-LOG_LINES:]),
                )
            comp.terminate()
        except Exception as e:  # a broken binary
            p.error(key, f"{r.config.fmu.name}: {type(e).__name__}: {e}")
        finally:
            with contextlib.suppress(Exception):
                comp.free()


_BUFFERS = {
    "Real": ctypes.c_double,
    "Integer": ctypes.c_int,
    "Boolean": ctypes.c_int,
    "String": ctypes.c_char_p,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
}


def _refused_outputs(comp: FmiInstance, outputs: list, key: str, p: Problems) -> bool:
    """Read every declared output once; report each one the binary refuses. True if any."""
    bad = False
    for port in outputs:
        vr = (ctypes.c_uint * 1)(port.vr)
        value = (_BUFFERS[port.kind] * 1)()
        seen = len(comp.log_lines)
        st = comp.getter(port.kind)(vr, 1, value)
        if st > 1:
            lines = list(comp.log_lines)[seen:][-LOG_LINES:]
            log = ("; FMU log: " + " | ".join(lines)) if lines else ""
            fmi = "fmi3" if port.ref is not None else "fmi2"
            call = f"fmi3Get{port.type}" if port.ref is not None else f"fmi2Get{port.kind}"
            name = status_name(st).replace("fmi2", fmi)
            p.error(
                key,
                f"output '{port.name}' cannot be read after initialization: "
                f"{call} returned {name}{log}",
            )
            bad = True
    return bad
