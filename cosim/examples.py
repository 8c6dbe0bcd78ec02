"""The example configs (``configs/`` of the repository), also for an installed robocosim.

The wheel ships them as ``cosim/example_configs/`` (copied there when the wheel is built,
``setup.py``); ``robocosim examples DIR`` writes them to ``DIR/configs/``. Their FMU paths are
``../build/fmus/*.fmu``, relative to the config file, so after ``cd DIR`` the FMUs go to
``build/fmus/``, where ``robocosim build-fmus`` puts them by default::

    robocosim examples work && cd work
    robocosim build-fmus                                # Python and native FMUs, build/fmus/
    robocosim run configs/hri_kr5.toml --out out/hri
    python -m cosim.demo                                # finds ./configs, writes out/demo/

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> with tempfile.TemporaryDirectory() as tmp:
...     written = write_examples(Path(tmp))
...     names = sorted(str(p.relative_to(tmp)) for p in written)
>>> "configs/hri_kr5.toml" in names and "configs/sweeps/hri_stiffness.toml" in names
True
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Where the wheel carries the example configs (``setup.py`` copies ``configs/`` there).
SHIPPED = Path(__file__).resolve().parent / "example_configs"


def example_configs() -> Path:
    """The folder of the example configs: the wheel's copy, else the checkout's ``configs/``.

    Returns
    -------
    pathlib.Path
        ``cosim/example_configs`` in an installed wheel, ``<repository>/configs`` in a clone.

    Raises
    ------
    FileNotFoundError
        When neither exists (a broken install).
    """
    for folder in (SHIPPED, ROOT / "configs"):
        if (folder / "hri_kr5.toml").is_file():
            return folder
    raise FileNotFoundError(f"no example configs in {SHIPPED} or {ROOT / 'configs'}")


def write_examples(dest: Path, force: bool = False) -> list[Path]:
    """Copy the example configs to ``dest/configs/`` (sub-folders kept).

    Parameters
    ----------
    dest : pathlib.Path
        The folder to write into (created); the configs expect their FMUs in
        ``dest/build/fmus/``.
    force : bool, optional
        Overwrite configs that exist (default False: an existing one is an error).

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    FileExistsError
        When a config exists already and ``force`` is false (nothing is written then).
    """
    source = example_configs()
    files = sorted(p for p in source.rglob("*.toml") if "__pycache__" not in p.parts)
    targets = [dest / "configs" / p.relative_to(source) for p in files]
    existing = [t for t in targets if t.exists()]
    if existing and not force:
        raise FileExistsError(
            f"{existing[0]} exists (and {len(existing) - 1} more); --force overwrites them"
        )
    for src, target in zip(files, targets, strict=True):
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    return targets


def cmd_examples(args: argparse.Namespace) -> int:
    """``robocosim examples DIR``: write the example configs and say what comes next.

    Parameters
    ----------
    args : argparse.Namespace
        ``dir`` (the folder) and ``force``.

    Returns
    -------
    int
        0, or 2 when a config exists (without ``--force``) or the folder cannot be written.
    """
    try:
        written = write_examples(args.dir, args.force)
    except (FileExistsError, OSError) as exc:
        print(f"examples: {exc}", file=sys.stderr)
        return 2
    print(f"examples: {len(written)} configs in {args.dir / 'configs'}; next, in {args.dir}:")
    print("  robocosim build-fmus        # the Python and native FMUs into build/fmus/")
    print("  robocosim run configs/hri_kr5.toml --out out/hri")
    print("  python -m cosim.demo        # the demo's report in out/demo/")
    return 0


def register(subparsers) -> None:
    """Add the ``examples`` subcommand to the robocosim parser.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The robocosim parser's subparsers.
    """
    p = subparsers.add_parser(
        "examples",
        help="write the example configs to DIR/configs",
        description="Write the example configs (the HRI scenario, its sweeps) to DIR/configs/; "
        "their FMU paths point at DIR/build/fmus/, where `robocosim build-fmus` run in DIR "
        "puts the FMUs.",
    )
    p.add_argument("dir", type=Path, help="the folder to write into (created)")
    p.add_argument("--force", action="store_true", help="overwrite configs that exist")
    p.set_defaults(func=cmd_examples)
