"""Build the native FMUs: ``python -m fmus.native.build --out build/fmus``.

For each model of :data:`fmus.native.models.MODELS` the build

1. generates C: the model's CasADi functions (:mod:`fmus.native.codegen`), the embedded robot
   catalog, the variable tables from the port table and the model's layout tables;
2. compiles every source with ``-Wall -Wextra -Werror`` (the CasADi-generated files with
   ``-Wno-unused-parameter`` added: CasADi's functions ignore their ``iw``/``w``/``mem``
   arguments, its only warning), all with ``-O2 -ffp-contract=off -fPIC -fvisibility=hidden
   -std=c99`` (no FMA contraction, so the rounding matches CasADi's virtual machine; only the
   FMI functions are exported), and links ``binaries/linux64/<modelIdentifier>.so``;
3. zips ``<out>/<modelIdentifier>.fmu`` with ``modelDescription.xml``, the binary, every C source
   in ``sources/`` and ``sources/buildDescription.xml``.

Idempotent and fast when up to date: the FMU stores a hash of everything that goes into it
(project sources, robot catalog, CasADi and compiler versions, flags); a matching FMU is left
alone without generating anything. Object files are cached by content in a per-user folder
(:func:`object_cache`, in the folder of :mod:`plant.compiled`'s CasADi libraries), shared by
every build whatever its ``--out``: a change in one file recompiles only that file, and a DH
robot's FMUs (``build-fmus --robot``, the demo's calibrated controller) reuse the objects of the
catalog's CasADi functions, which are the same files. Needs only
``gcc`` and this virtualenv (the FMI 2.0 headers come from fmpy's ``c-code`` folder).

Examples
--------
No FMU is built here: the GUID follows from the build hash, and the build description lists
the sources with the base flags.

>>> guid_of("0123456789abcdef" * 4)
'{01234567-89ab-cdef-0123-456789abcdef}'
>>> xml = build_description(MODELS["JointDisturbance"], {"model.c": True, "step.c": False})
>>> config = ET.fromstring(xml).find("BuildConfiguration")
>>> config.get("modelIdentifier"), [s.get("name") for s in config.iter("SourceFile")]
('JointDisturbanceNative', ['model.c', 'step.c'])
>>> config.find("SourceFileSet").get("compilerOptions") == " ".join(BASE_FLAGS)
True
"""

from __future__ import annotations

import argparse
import concurrent.futures
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import casadi as ca

from fmus.native.codegen import GLIBC_HEADER
from fmus.native.models import MODELS, NativeModel

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
#: Hand-written C shared by every native FMU (the model's own file is added).
COMMON_SOURCES = ("rcs_glibc.h", "rcs_fmu.h", "fmi2_wrapper.c")
BASE_FLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-fvisibility=hidden", "-std=c99")
STRICT_FLAGS = ("-Wall", "-Wextra", "-Werror", "-D_POSIX_C_SOURCE=200809L")
#: CasADi's generated functions ignore some of their arguments (iw, w, mem): the only warning.
CASADI_FLAGS = ("-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter", "-DCASADI_SYMBOL_EXPORT=")
HASH_FILE = "extra/org.robocosim.native/build_hash.txt"
PLATFORM = "linux64"


class BuildError(RuntimeError):
    """A native build step failed (message names the file and the command).

    ``build_all`` reports it in one line and returns 1.
    """


def fmi_headers() -> Path:
    """fmpy's folder with the FMI 2.0 headers (``fmi2Functions.h`` ...).

    Returns
    -------
    pathlib.Path
        fmpy's ``c-code`` folder.

    Raises
    ------
    BuildError
        When the headers are not there.
    """
    import fmpy

    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise BuildError(f"FMI 2.0 headers not found in {folder} (is fmpy installed?)")
    return folder


def compiler() -> str:
    """The C compiler.

    Returns
    -------
    str
        ``$CC``, else the path of ``gcc``.

    Raises
    ------
    BuildError
        When there is none.
    """
    cc = os.environ.get("CC") or shutil.which("gcc")
    if not cc:
        raise BuildError("no C compiler: install gcc or set CC")
    return cc


def compiler_version(cc: str) -> str:
    """The first line of ``cc --version`` (part of every hash).

    Parameters
    ----------
    cc : str
        The compiler.

    Returns
    -------
    str
        The version line, or ``cc`` itself when it does not answer.
    """
    proc = subprocess.run([cc, "--version"], capture_output=True, text=True)
    return proc.stdout.splitlines()[0] if proc.returncode == 0 and proc.stdout else cc


INPUTS_FILE = "extra/org.robocosim.native/inputs.txt"


def fixed_inputs() -> list[Path]:
    """Files every native FMU depends on besides the Python modules it imports.

    Returns
    -------
    list of pathlib.Path
        The C sources and headers of this folder, its Python files (the build itself) and the
        robot catalog, sorted.
    """
    files = [p for p in HERE.iterdir() if p.suffix in (".c", ".h", ".py")]
    files += sorted((ROOT / "plant" / "robots").glob("*.toml"))
    return sorted(files)


def imported_project_files() -> list[Path]:
    """Project Python files imported in this process (those that generated the C code).

    Returns
    -------
    list of pathlib.Path
        Sorted; files under ``tests``, ``build``, ``bench`` and dot folders are left out.
    """
    found = set()
    for module in list(sys.modules.values()):
        f = getattr(module, "__file__", None)
        if not f:
            continue
        path = Path(f).resolve()
        if path.suffix != ".py" or ROOT not in path.parents:
            continue
        top = path.relative_to(ROOT).parts[0]
        if not top.startswith(".") and top not in ("tests", "build", "bench"):
            found.add(path)
    return sorted(found)


def input_hash(model: NativeModel, cc: str, files: list[Path]) -> str | None:
    """Hash of ``files`` (relative to the project) plus the tool versions and flags.

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model (its identifier).
    cc : str
        The compiler (its version line).
    files : list of pathlib.Path
        The input files, inside the project.

    Returns
    -------
    str or None
        SHA-256 (hex), or ``None`` when a file is missing.
    """
    h = hashlib.sha256()
    for f in sorted(set(files)):
        if not f.is_file():
            return None
        h.update(str(f.relative_to(ROOT)).encode())
        h.update(f.read_bytes())
    h.update(f"casadi {ca.__version__} | {compiler_version(cc)} | {model.identifier}".encode())
    h.update(model.data_digest.encode())
    h.update(" ".join(BASE_FLAGS + STRICT_FLAGS + CASADI_FLAGS).encode())
    h.update((fmi_headers() / "fmi2FunctionTypes.h").read_bytes())
    return h.hexdigest()


def _read(fmu: Path, member: str) -> str | None:
    try:
        with zipfile.ZipFile(fmu) as z:
            return z.read(member).decode()
    except (KeyError, OSError, zipfile.BadZipFile):
        return None


def stored_hash(fmu: Path) -> str | None:
    """The build hash stored in a native FMU.

    Parameters
    ----------
    fmu : pathlib.Path
        The ``.fmu`` file.

    Returns
    -------
    str or None
        The content of its :data:`HASH_FILE`, or ``None`` (missing file, not a zip, no hash).
    """
    text = _read(fmu, HASH_FILE)
    return text.strip() if text else None


def current_hash(model: NativeModel, fmu: Path, cc: str | None = None) -> str | None:
    """The hash the FMU would have if built now from its recorded inputs.

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model.
    fmu : pathlib.Path
        The ``.fmu`` file (its :data:`INPUTS_FILE`).
    cc : str or None, optional
        The compiler (default ``None``: :func:`compiler`).

    Returns
    -------
    str or None
        Equal to :func:`stored_hash` when the FMU is up to date; ``None`` if it records no
        inputs or one is gone.
    """
    listed = _read(fmu, INPUTS_FILE)
    if listed is None:
        return None
    files = [ROOT / line for line in listed.splitlines() if line.strip()]
    return input_hash(model, cc or compiler(), files + fixed_inputs())


def up_to_date(model: NativeModel, fmu: Path) -> bool:
    """True when ``fmu`` exists and was built from the current sources.

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model.
    fmu : pathlib.Path
        The ``.fmu`` file.

    Returns
    -------
    bool
        Whether its stored hash equals :func:`current_hash`.
    """
    stored = stored_hash(fmu) if fmu.is_file() else None
    return stored is not None and current_hash(model, fmu) == stored


def guid_of(digest: str) -> str:
    """A GUID derived from the build hash (the same sources give the same GUID).

    Parameters
    ----------
    digest : str
        A hex digest of at least 32 digits.

    Returns
    -------
    str
        ``{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}`` from its first 32 digits.
    """
    return "{" + str(uuid.UUID(digest[:32])) + "}"


def generate_sources(model: NativeModel, folder: Path) -> dict[str, bool]:
    """Write every C source of ``model`` into ``folder`` except ``model_tables.h`` (it holds
    the GUID, see :func:`write_guid_header`).

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model.
    folder : pathlib.Path
        The ``sources`` folder (created).

    Returns
    -------
    dict of str to bool
        C file to compile -> whether it gets the strict flags (False for the CasADi-generated
        files).
    """
    from fmus.native.codegen import generate_function, robots_source
    from fmus.native.tables import tables_source

    folder.mkdir(parents=True, exist_ok=True)
    extra = [h for c in model.c_sources for h in (c, Path(c).with_suffix(".h").name)]
    for name in (*COMMON_SOURCES, model.source, *extra):
        shutil.copy2(HERE / name, folder / name)
    c_files = {"fmi2_wrapper.c": True, model.source: True}
    c_files.update({name: True for name in model.c_sources})
    fn_headers = []
    for name, fn in model.functions().items():
        generate_function(fn, name, folder)
        c_files[f"{name}.c"] = False
        fn_headers.append(f'#include "{name}.h"')
    robots_h, robots_c = robots_source(model.chain, model.embedded())
    files = {
        "robots.h": robots_h,
        "robots.c": robots_c,
        "model_tables.c": tables_source(model.spec),
        "model_data.h": "\n".join(
            [
                "/* Generated by fmus/native/models.py; do not edit. */",
                "#ifndef RCS_MODEL_DATA_H",
                "#define RCS_MODEL_DATA_H",
                *fn_headers,
                model.extra_header(),
                "#endif",
                "",
            ]
        ),
        "model_data.c": '#include "model_data.h"\n' + model.extra_source() + "\n",
    }
    for name, text in files.items():
        (folder / name).write_text(text)
    c_files.update({"robots.c": True, "model_tables.c": True, "model_data.c": True})
    return c_files


def write_guid_header(model: NativeModel, folder: Path, guid: str) -> None:
    """Write ``model_tables.h`` (slot macros and the GUID).

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model.
    folder : pathlib.Path
        The ``sources`` folder.
    guid : str
        The GUID (:func:`guid_of`).
    """
    from fmus.native.tables import tables_header

    (folder / "model_tables.h").write_text(tables_header(model.spec, model.identifier, guid))


def object_cache() -> Path:
    """The per-user folder of compiled objects that every native build shares.

    An object is named by the hash of its source, the flags, the compiler version and the
    headers it can include (all headers of its folder for the hand-written files, ``rcs_glibc.h``
    for the CasADi-generated ones), so an object found there is the one the compiler would make.

    Returns
    -------
    pathlib.Path
        ``native_objects`` in :func:`plant.compiled.cache_dir` (``$ROBOCOSIM_CACHE``, else
        ``~/.cache/robocosim/casadi``); it need not exist yet.
    """
    from plant.compiled import cache_dir

    return cache_dir() / "native_objects"


def _compile(cc: str, src: Path, strict: bool, cache: Path, headers_digest: str) -> Path:
    flags = [*BASE_FLAGS, *(STRICT_FLAGS if strict else CASADI_FLAGS)]
    h = hashlib.sha256(src.read_bytes())
    h.update(" ".join(flags).encode())
    h.update(compiler_version(cc).encode())
    if strict:
        h.update(headers_digest.encode())
    elif (src.parent / GLIBC_HEADER).is_file():  # the one header the generated files include
        h.update((src.parent / GLIBC_HEADER).read_bytes())
    obj = cache / f"{src.stem}-{h.hexdigest()[:24]}.o"
    if obj.is_file():
        return obj
    tmp = obj.with_suffix(f".{os.getpid()}.tmp")
    cmd = [cc, *flags, "-I", str(src.parent), "-I", str(fmi_headers()), "-c", str(src)]
    cmd += ["-o", str(tmp)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling {src.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    tmp.replace(obj)
    return obj


def compile_objects(units: list[tuple[Path, dict[str, bool]]], cache: Path) -> list[list[Path]]:
    """Compile the C files of several source folders at once, one compiler per CPU.

    The files of all folders share one queue, the largest first: a large generated file of one
    FMU compiles while the other CPU takes the smaller files of every FMU.

    Parameters
    ----------
    units : list of tuple
        ``(sources, c_files)`` per FMU: the folder of its C files and C file -> strict flags
        (:func:`generate_sources`).
    cache : pathlib.Path
        Object-file cache, by content, flags and compiler (created).

    Returns
    -------
    list of list of pathlib.Path
        The object files of each unit, in the order of its ``c_files``.

    Raises
    ------
    BuildError
        When compiling fails (message holds the command and its output).
    """
    cc = compiler()
    cache.mkdir(parents=True, exist_ok=True)
    jobs = []
    for sources, c_files in units:
        headers = hashlib.sha256()
        for hdr in sorted(sources.glob("*.h")):
            headers.update(hdr.name.encode() + hdr.read_bytes())
        jobs += [(sources / f, c_files[f], headers.hexdigest()) for f in c_files]
    largest_first = sorted(jobs, key=lambda job: -job[0].stat().st_size)
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        started = {src: pool.submit(_compile, cc, src, strict, cache, headers)
                   for src, strict, headers in largest_first}  # fmt: skip
        objects = [started[src].result() for src, _, _ in jobs]
    found, start = [], 0
    for _, c_files in units:
        found.append(objects[start : start + len(c_files)])
        start += len(c_files)
    return found


def link_library(objects: list[Path], out_so: Path) -> None:
    """Link ``objects`` and ``libm`` into the shared library ``out_so`` (no undefined symbol).

    Parameters
    ----------
    objects : list of pathlib.Path
        The object files.
    out_so : pathlib.Path
        The shared library to write (its folder is created).

    Raises
    ------
    BuildError
        When linking fails (message holds the command and its output).
    """
    out_so.parent.mkdir(parents=True, exist_ok=True)
    cmd = [compiler(), "-shared", "-Wl,-z,defs", "-o", str(out_so), *map(str, objects), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"linking {out_so.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")


def compile_library(sources: Path, c_files: dict[str, bool], out_so: Path, cache: Path) -> None:
    """Compile ``c_files`` (in ``sources``) in parallel and link ``out_so``.

    Parameters
    ----------
    sources : pathlib.Path
        The folder of the C files.
    c_files : dict of str to bool
        C file -> strict flags (:func:`generate_sources`).
    out_so : pathlib.Path
        The shared library to link.
    cache : pathlib.Path
        Object-file cache, by content, flags and compiler.

    Raises
    ------
    BuildError
        When compiling or linking fails (message holds the command and its output).
    """
    [objects] = compile_objects([(sources, c_files)], cache)
    link_library(objects, out_so)


def build_description(model: NativeModel, c_files: dict[str, bool]) -> bytes:
    """``sources/buildDescription.xml`` (FMI 3.0 schema, as FMI 2.0.4 recommends).

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model (its identifier).
    c_files : dict of str to bool
        The C files to compile.

    Returns
    -------
    bytes
        The UTF-8 XML: the sources (sorted), :data:`BASE_FLAGS`, the preprocessor definition,
        include folder and ``libm``.
    """
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model.identifier)
    files = ET.SubElement(
        config,
        "SourceFileSet",
        language="C99",
        compilerOptions=" ".join(BASE_FLAGS),
    )
    for name in sorted(c_files):
        ET.SubElement(files, "SourceFile", name=name)
    ET.SubElement(files, "PreprocessorDefinition", name="CASADI_SYMBOL_EXPORT", value="")
    ET.SubElement(files, "IncludeDirectory", name=".")
    ET.SubElement(config, "Library", name="m")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def build_model(
    model: NativeModel, out: Path, force: bool = False, cache: Path | None = None
) -> tuple[Path, bool]:
    """Build one native FMU into ``out`` unless it is up to date (:func:`up_to_date`).

    Parameters
    ----------
    model : fmus.native.models.NativeModel
        The model.
    out, force, cache
        As for :func:`build_models`.

    Returns
    -------
    tuple of (pathlib.Path, bool)
        ``<out>/<modelIdentifier>.fmu`` and whether it was built.

    Raises
    ------
    BuildError
        As :func:`build_models`.
    """
    [done] = build_models([model], out, force, cache)
    return done


def build_models(
    models: list[NativeModel], out: Path, force: bool = False, cache: Path | None = None
) -> list[tuple[Path, bool]]:
    """Build several native FMUs into ``out``, each unless it is up to date; the C files of
    all that are built compile together (:func:`compile_objects`).

    Parameters
    ----------
    models : list of fmus.native.models.NativeModel
        The models (distinct identifiers).
    out : pathlib.Path
        Output folder (created).
    force : bool, optional
        Rebuild even if up to date (default False).
    cache : pathlib.Path or None, optional
        Object-file cache (default ``None``: :func:`object_cache`).

    Returns
    -------
    list of tuple
        ``(path, rebuilt)`` per model, in order: ``<out>/<modelIdentifier>.fmu`` and whether it
        was built.

    Raises
    ------
    BuildError
        When there is no compiler, or compiling or linking fails.
    """
    cc = compiler()
    out.mkdir(parents=True, exist_ok=True)
    fmus = [out / f"{model.identifier}.fmu" for model in models]
    stale = [k for k, model in enumerate(models) if force or not up_to_date(model, fmus[k])]
    with tempfile.TemporaryDirectory(prefix="rcs_native_") as tmp:
        staged = {}
        for k in stale:  # generated one after the other (CasADi), compiled all at once
            sources = Path(tmp) / models[k].identifier / "sources"
            c_files = generate_sources(models[k], sources)
            inputs = imported_project_files()
            digest = input_hash(models[k], cc, inputs + fixed_inputs())
            write_guid_header(models[k], sources, guid_of(digest))
            staged[k] = (sources, c_files, inputs, digest)
        units = [(staged[k][0], staged[k][1]) for k in stale]
        objects = compile_objects(units, cache or object_cache())
        for k, found in zip(stale, objects, strict=True):
            _package(models[k], fmus[k], *staged[k], found)
    return [(fmu, k in staged) for k, fmu in enumerate(fmus)]


def _package(model: NativeModel, fmu: Path, sources: Path, c_files: dict[str, bool],
             inputs: list[Path], digest: str, objects: list[Path]) -> None:  # fmt: skip
    """Link the library of ``model`` and zip ``fmu`` (written atomically)."""
    from fmus.native.tables import model_description

    so = sources.parent / "binaries" / PLATFORM / f"{model.identifier}.so"
    link_library(objects, so)
    guid = guid_of(digest)
    part = fmu.with_suffix(f".fmu.{os.getpid()}.tmp")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(
            "modelDescription.xml",
            model_description(
                model.spec,
                model.identifier,
                guid,
                list(c_files),
                model.max_output_derivative_order,
                model.interpolates_inputs,
            ),
        )
        z.write(so, f"binaries/{PLATFORM}/{so.name}")
        for f in sorted(sources.iterdir()):
            z.write(f, f"sources/{f.name}")
        z.writestr("sources/buildDescription.xml", build_description(model, c_files))
        z.writestr(HASH_FILE, digest + "\n")
        z.writestr(INPUTS_FILE, "".join(f"{f.relative_to(ROOT)}\n" for f in inputs))
    part.replace(fmu)


def build_all(out: Path, force: bool = False, only: list[str] | None = None) -> int:
    """Build every native FMU (or those named in ``only``); one line printed each.

    Parameters
    ----------
    out : pathlib.Path
        Output folder.
    force : bool, optional
        Rebuild even if up to date (default False).
    only : list of str or None, optional
        Model names (default ``None``: all of :data:`fmus.native.models.MODELS`).

    Returns
    -------
    int
        0, 1 when a build step failed (message on stderr), 2 for an unknown model name.
    """
    names = only or list(MODELS)
    unknown = [n for n in names if n not in MODELS]
    if unknown:
        print(f"fmus.native.build: unknown model {unknown}; expected some of {sorted(MODELS)}")
        return 2
    try:
        for path, rebuilt in build_models([MODELS[name] for name in names], out, force):
            print(f"{'built' if rebuilt else 'ok   '} {path}")
    except BuildError as exc:
        print(f"fmus.native.build: {exc}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m fmus.native.build [--out DIR] [--force] [NAMES...]``.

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
        prog="python -m fmus.native.build", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--out", type=Path, default=ROOT / "build" / "fmus", help="output folder")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("names", nargs="*", help=f"models (default all: {', '.join(MODELS)})")
    args = parser.parse_args(argv)
    return build_all(args.out, args.force, args.names or None)


if __name__ == "__main__":
    sys.exit(main())
