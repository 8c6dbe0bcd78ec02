"""Build the robocosim FMUs: ``python -m fmus.build --out build/fmus``.

For each shell whose model packages import (:data:`SHELLS`), the build

1. stages the project packages the shell imports (``PACKAGES`` of its module: ``*.py`` files and
   the robot catalog ``plant/robots/*.toml``) under a package of the FMU's own with an entry
   script for pythonfmu (:mod:`fmus.vendor`), the pre-built CasADi functions (``FUNCTIONS``,
   see :mod:`fmus.functions`) and a ``requirements.txt`` of the third-party dependencies;
2. runs pythonfmu's ``FmuBuilder`` with ``needsExecutionTool=false`` and FMU-state support;
3. post-processes ``modelDescription.xml`` from the port table: units and
   ``<UnitDefinitions>``, Real start values written exactly (shortest round-trip repr),
   ``<Outputs>`` with their real ``dependencies`` (direct feedthrough) and
   the ``<InitialUnknowns>`` pythonfmu omits.

It is idempotent: an FMU whose inputs (sources, catalog, versions) hash to the value stored in its
``resources/build_hash.txt`` is left untouched.

Examples
--------
No FMU is built here: the shells built once per robot, and a capability every FMU declares
(step 3 is :func:`fmus.model_description.postprocess_model_description`, whose docstring shows
it on a spring):

>>> ROBOT_SHELLS, CAPABILITIES["canGetAndSetFMUstate"]
(('RobotPlant', 'TrajectoryController'), True)
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import casadi as ca
import pythonfmu
from pythonfmu.builder import FmuBuilder

from fmus.functions import SUBDIR, write_function
from fmus.model_description import CAPABILITIES, postprocess_model_description
from fmus.ports import FmuSpec
from fmus.vendor import entry_script, rewrite_imports, vendor_name

ROOT = Path(__file__).resolve().parent.parent
HASH_FILE = "resources/build_hash.txt"

#: Model name -> shell module. A shell whose module (or the model it wraps) cannot be imported
#: is skipped with a message.
SHELLS: dict[str, str] = {
    "Human": "fmus.human_fmu",
    "RobotPlant": "fmus.robot_plant_fmu",
    "ImpedanceController": "fmus.impedance_fmu",
    "TrajectoryController": "fmus.trajectory_fmu",
    "JointDisturbance": "fmus.disturbance_fmu",
}

#: Third-party packages an FMU needs installed in the host's Python (pythonfmu itself is bundled).
REQUIREMENTS = ("numpy>=1.26", "casadi>=3.6.5", "tomli-w>=1.0")


@dataclass(frozen=True)
class ShellInfo:
    """What the build needs to know about one shell module.

    Parameters
    ----------
    name : str
        Model name (the shell class's name, a key of :data:`SHELLS`).
    module : module
        The imported shell module.
    spec : fmus.ports.FmuSpec
        The shell's port table.
    script : pathlib.Path
        The shell module's file (pythonfmu's script).
    packages : tuple of str
        Project packages the FMU bundles (the module's ``PACKAGES``).
    functions : dict
        File key to builder of the functions shipped pre-built (the module's ``FUNCTIONS``).
    extra_files : dict of str to bytes, optional
        Further files written into the FMU's resources, by name (the embedded robot of an FMU
        built for one robot, :mod:`fmus.embedded`); default none.
    """

    name: str
    module: object
    spec: FmuSpec
    script: Path
    packages: tuple[str, ...]
    functions: dict
    extra_files: dict = field(default_factory=dict)


def available_shells() -> tuple[dict[str, ShellInfo], dict[str, str]]:
    """Import every shell module of :data:`SHELLS`.

    Returns
    -------
    found : dict of str to ShellInfo
        The shells whose module imports, by model name.
    skipped : dict of str to str
        The others: model name to the reason (the ImportError).
    """
    found, skipped = {}, {}
    for name, module_name in SHELLS.items():
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            skipped[name] = f"{module_name} not importable ({exc})"
            continue
        cls = getattr(module, name)
        found[name] = ShellInfo(
            name=name,
            module=module,
            spec=cls.spec,
            script=Path(module.__file__).resolve(),
            packages=tuple(module.PACKAGES),
            functions=dict(module.FUNCTIONS),
        )
    return found, skipped


def _package_files(package: str) -> list[Path]:
    base = ROOT / package
    files = [p for p in sorted(base.rglob("*.py")) if "__pycache__" not in p.parts]
    files += sorted(base.rglob("*.toml"))
    if package == "fmus":  # native C FMUs are not part of the Python FMUs
        files = [p for p in files if "native" not in p.relative_to(base).parts]
    return files


def source_hash(info: ShellInfo) -> str:
    """Hash of everything that goes into the FMU (so an unchanged FMU is not rebuilt).

    Parameters
    ----------
    info : ShellInfo
        The shell.

    Returns
    -------
    str
        SHA-256 (hex) of the bundled package files (paths and bytes), the pythonfmu and
        CasADi versions, pythonfmu's ``fmi2slave.py``, the status layer and its header.
    """
    h = hashlib.sha256()
    for pkg in info.packages:
        for f in _package_files(pkg):
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    h.update(f"pythonfmu {pythonfmu.__version__} casadi {ca.__version__}".encode())
    h.update(Path(pythonfmu.__file__).parent.joinpath("fmi2slave.py").read_bytes())
    h.update(STATUS_SHIM.read_bytes())
    h.update((ROOT / "fmus" / "native" / "rcs_glibc.h").read_bytes())
    for name, data in sorted(info.extra_files.items()):
        h.update(name.encode())
        h.update(data)
    return h.hexdigest()


#: The shells that are built for one robot (``robocosim build-fmus --robot``).
ROBOT_SHELLS = ("RobotPlant", "TrajectoryController")


def robot_shells(robot) -> dict[str, ShellInfo]:
    """The RobotPlant and TrajectoryController shells built for one robot.

    Each carries the robot in its resources (:func:`fmus.embedded.embedded_files`), has the
    ports of :func:`fmus.controller_ports.robot_specs` and ships the functions for the robot's
    chain.

    Parameters
    ----------
    robot : plant.robot.Robot or plant.chain_robot.ChainRobot
        The robot, with dynamics.

    Returns
    -------
    dict of str to ShellInfo
        By model name (:data:`ROBOT_SHELLS`).

    Raises
    ------
    ValueError
        When the robot has no dynamics.
    """
    from fmus.controller_ports import robot_specs
    from fmus.embedded import chain_spec, embedded_files

    if not robot.has_dynamics:
        raise ValueError(f"robot {robot.name!r} has no dynamics (masses, inertias)")
    files = embedded_files(robot)
    found, skipped = available_shells()
    missing = [name for name in ROBOT_SHELLS if name not in found]
    if missing:
        raise ValueError(f"cannot build {missing}: {[skipped[m] for m in missing]}")
    specs = dict(zip(ROBOT_SHELLS, robot_specs(robot), strict=True))
    return {
        name: replace(
            found[name],
            spec=specs[name],
            functions=found[name].module.functions_for(chain_spec(robot)),
            extra_files=files,
        )
        for name in ROBOT_SHELLS
    }


def _stage(info: ShellInfo, stage: Path, package: str) -> list[Path]:
    """Copy the packages under ``package`` (:mod:`fmus.vendor`), write functions and
    requirements; returns the project files."""
    vendored = stage / package
    vendored.mkdir(parents=True)
    (vendored / "__init__.py").write_text(f'"""robocosim, as bundled in the {info.name} FMU."""\n')
    for pkg in info.packages:
        for f in _package_files(pkg):
            dest = vendored / f.relative_to(ROOT)
            dest.parent.mkdir(parents=True, exist_ok=True)
            if f.suffix == ".py":
                text = rewrite_imports(f.read_text(encoding="utf-8"), package, info.packages)
                dest.write_text(text, encoding="utf-8")
            else:
                shutil.copy2(f, dest)
    project = [vendored]
    if info.functions:
        casadi_dir = stage / SUBDIR
        for key, builder in info.functions.items():
            write_function(builder(), casadi_dir, key)
        project.append(casadi_dir)
    shell_folder = vendored / info.script.relative_to(ROOT).parent  # beside the shell module
    for name, data in info.extra_files.items():
        (shell_folder / name).write_bytes(data)
    req = stage / "requirements.txt"
    req.write_text("\n".join(REQUIREMENTS) + "\n")
    project.append(req)
    return project


#: The status layer over pythonfmu's library (its docstring says what it changes).
STATUS_SHIM = ROOT / "fmus" / "status_shim.c"
#: What pythonfmu's linux64 library is renamed to when the status layer takes its place.
INNER_SUFFIX = "_pythonfmu.so"


def compile_status_shim(out: Path) -> Path | None:
    """Compile :data:`STATUS_SHIM` into ``out`` (a linux64 shared library).

    Parameters
    ----------
    out : pathlib.Path
        The library to write.

    Returns
    -------
    pathlib.Path or None
        ``out``; ``None`` when this is not Linux or there is no C compiler (the FMU then ships
        pythonfmu's library alone).

    Raises
    ------
    RuntimeError
        When the compiler fails; the message holds the command and its output.
    """
    if not sys.platform.startswith("linux"):
        return None
    from fmus.native.build import BuildError, compiler, fmi_headers

    try:
        cc = compiler()
    except BuildError:
        return None
    cmd = [cc, "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99", "-Wall", "-Wextra"]
    cmd += ["-Werror", "-I", str(ROOT / "fmus" / "native"), "-I", str(fmi_headers())]
    cmd += [f'-DRCS_INNER_SUFFIX="{INNER_SUFFIX}"', str(STATUS_SHIM), "-o", str(out)]
    proc = subprocess.run([*cmd, "-ldl", "-pthread"], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {STATUS_SHIM.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return out


def derivative_capabilities(shell: type) -> dict:
    """The derivative flags of a shell class (:mod:`fmus.shell`, "Derivatives").

    Parameters
    ----------
    shell : class
        A :class:`fmus.shell.Shell` subclass.

    Returns
    -------
    dict
        ``canInterpolateInputs`` and ``maxOutputDerivativeOrder`` for ``<CoSimulation>``.
    """
    return {
        "canInterpolateInputs": bool(shell.interpolates_inputs),
        "maxOutputDerivativeOrder": int(shell.max_output_derivative_order),
    }


def _rewrite_fmu(
    fmu: Path,
    spec: FmuSpec,
    build_hash: str,
    shim: Path | None = None,
    capabilities: dict | None = None,
) -> None:
    tmp = fmu.with_suffix(".fmu.tmp")
    library = f"binaries/linux64/{spec.name}.so"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            name = item.filename
            if name == "modelDescription.xml":
                data = postprocess_model_description(data, spec, capabilities)
            elif name == library and shim is not None:
                name = library[: -len(".so")] + INNER_SUFFIX
                dst.writestr(library, shim.read_bytes())
            dst.writestr(name, data)
        dst.writestr(HASH_FILE, build_hash + "\n")
    tmp.replace(fmu)


def stored_hash(fmu: Path) -> str | None:
    """The build hash stored in an FMU.

    Parameters
    ----------
    fmu : pathlib.Path
        The ``.fmu`` file.

    Returns
    -------
    str or None
        The content of its :data:`HASH_FILE`, or ``None`` (missing file, not a zip, no hash).
    """
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read(HASH_FILE).decode().strip()
    except (KeyError, OSError, zipfile.BadZipFile):
        return None


def build_fmu(info: ShellInfo, out: Path, force: bool = False) -> tuple[Path, bool]:
    """Build one FMU into ``out`` unless it is up to date (:func:`source_hash`).

    Parameters
    ----------
    info : ShellInfo
        The shell.
    out : pathlib.Path
        Output folder (created).
    force : bool, optional
        Rebuild even if up to date (default False).

    Returns
    -------
    path : pathlib.Path
        ``<out>/<name>.fmu``.
    rebuilt : bool
        Whether it was built (False: up to date, untouched).
    """
    out.mkdir(parents=True, exist_ok=True)
    fmu = out / f"{info.name}.fmu"
    digest = source_hash(info)
    if not force and fmu.is_file() and stored_hash(fmu) == digest:
        return fmu, False
    precompile([info])  # missing libraries compiled in parallel (staging copies them)
    with tempfile.TemporaryDirectory(prefix=f"rcs_{info.name}_") as tmp:
        stage = Path(tmp) / "stage"
        package = vendor_name(info.name, digest)
        project = _stage(info, stage, package)
        script = stage / f"{package}_fmu.py"
        script.write_text(entry_script(package, info.module.__name__, info.name))
        try:
            built = FmuBuilder.build_FMU(
                script,
                dest=Path(tmp) / f"{info.name}.fmu",
                project_files=project,
                **CAPABILITIES,
            )
        finally:  # pythonfmu imported the staged copy to describe it: forget it
            for name in [n for n in sys.modules if n.split(".")[0] in (package, script.stem)]:
                del sys.modules[name]
            if str(stage) in sys.path:
                sys.path.remove(str(stage))
        shim = compile_status_shim(Path(tmp) / "status_shim.so")
        shell = getattr(info.module, info.name)
        _rewrite_fmu(Path(built), info.spec, digest, shim, derivative_capabilities(shell))
        shutil.move(str(built), fmu)
    return fmu, True


def precompile(infos: list[ShellInfo]) -> None:
    """Compile the shipped functions of ``infos`` missing from the :mod:`plant.compiled` cache,
    in parallel (one compiler per CPU); no-op without a compiler.

    Parameters
    ----------
    infos : list of ShellInfo
        The shells about to be built.
    """
    from plant import compiled

    if compiled.library_suffix() is None or compiled.compiler() is None:
        return
    jobs = {}
    for info in infos:
        for builder in info.functions.values():
            fn = builder()
            path = compiled.library_path(fn)
            if not path.is_file():
                jobs[path] = fn
    if jobs:
        print(f"compiling {len(jobs)} CasADi functions: {', '.join(p.name for p in jobs)}")
        compiled.compile_many([(fn, p) for p, fn in jobs.items()])


def build_all(out: Path, force: bool = False, only: list[str] | None = None) -> int:
    """Build every available FMU (or those in ``only``); prints one line each.

    Parameters
    ----------
    out : pathlib.Path
        Output folder.
    force : bool, optional
        Rebuild even if up to date (default False).
    only : list of str or None, optional
        Model names to build (default ``None``: all of :data:`SHELLS`).

    Returns
    -------
    int
        0, or 1 when a name is unknown (a skipped shell, whose module does not import, is not
        an error).
    """
    found, skipped = available_shells()
    status = 0
    stale = [
        found[n]
        for n in only or list(SHELLS)
        if n in found and (force or stored_hash(out / f"{n}.fmu") != source_hash(found[n]))
    ]
    precompile(stale)
    for name in only or list(SHELLS):
        if name not in SHELLS:
            print(f"build-fmus: unknown FMU {name!r}; expected one of {sorted(SHELLS)}")
            status = 1
        elif name in skipped:
            print(f"skip  {name}: {skipped[name]}")
        else:
            path, rebuilt = build_fmu(found[name], out, force)
            print(f"{'built' if rebuilt else 'ok   '} {path}")
    return status


def main(argv: list[str] | None = None) -> int:
    """``python -m fmus.build [--out DIR] [--force] [NAMES...]``.

    Parameters
    ----------
    argv : list of str or None, optional
        The arguments (default ``None``: ``sys.argv[1:]``).

    Returns
    -------
    int
        The status of :func:`build_all`.
    """
    parser = argparse.ArgumentParser(
        prog="python -m fmus.build", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "fmus", help="output folder")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument(
        "names", nargs="*", help=f"FMUs to build (default all: {', '.join(SHELLS)})"
    )
    args = parser.parse_args(argv)
    return build_all(args.out, args.force, args.names or None)


if __name__ == "__main__":
    sys.exit(main())
