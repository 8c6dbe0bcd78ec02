"""The ``connections = [...]`` block of the HRI configs, derived from the monolithic wiring.

    python -m cosim.hri_configs [--check]      (or: make configs)

The HRI scenario's connections are declared once, as
:data:`controllers.monolithic.CONNECTIONS` (the wiring of the monolithic reference simulation).
Each committed config ``configs/hri_*.toml`` carries the same list in the config syntax
(``docs/config.md``): ``"src.out -> dst.in"``, a destination slice written as the 1-based
inclusive range ``in[first..last]``. This command rewrites only that block of each config (the
comments and every other table stay as written); ``--check`` writes nothing and exits 1 naming
each config whose block differs.

Examples
--------
>>> from cosim.hri_configs import connection_text
>>> connection_text(("human", "f", "plant", "f_ext", slice(0, 3)))
'human.f -> plant.f_ext[1..3]'
>>> connection_text(("plant", "x", "human", "x", slice(None)))
'plant.x -> human.x'
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from controllers.monolithic import CONNECTIONS

ROOT = Path(__file__).resolve().parent.parent
#: The committed configs of the HRI scenario whose connections this module writes.
CONFIG_GLOB = "configs/hri_*.toml"
#: The command that rewrites them (named in the error of a stale config).
COMMAND = "make configs (python -m cosim.hri_configs)"

#: The comment line the block starts with, so a reader of a config knows where to edit it.
MARKER = "# connections: written by `make configs` from controllers.monolithic.CONNECTIONS"
_BLOCK = re.compile(
    r"^(?:" + re.escape(MARKER) + r"\n)?connections = \[\n.*?^\]\n", re.DOTALL | re.MULTILINE
)


def connection_text(connection: tuple) -> str:
    """One connection of :data:`controllers.monolithic.CONNECTIONS` in the config syntax.

    Parameters
    ----------
    connection : tuple
        ``(source instance, output, destination instance, input, destination slice)``; the
        slice is 0-based with a step of 1, ``slice(None)`` for the whole input.

    Returns
    -------
    text : str
        ``"src.out -> dst.in"`` or ``"src.out -> dst.in[first..last]"`` (1-based, inclusive).

    Raises
    ------
    ValueError
        When the slice has a step other than 1 or an open end other than the whole input.
    """
    src, out, dst, inp, sl = connection
    target = f"{dst}.{inp}"
    if sl != slice(None):
        if sl.step not in (None, 1) or sl.start is None or sl.stop is None:
            raise ValueError(f"connection {src}.{out} -> {target}: slice {sl} is not a range")
        target += f"[{sl.start + 1}..{sl.stop}]"
    return f"{src}.{out} -> {target}"


def connections_block() -> str:
    """The ``connections = [...]`` block every HRI config carries, after its :data:`MARKER` line.

    Returns
    -------
    block : str
        TOML text, one quoted connection per line, ending with a newline.
    """
    lines = [f'    "{connection_text(c)}",' for c in CONNECTIONS]
    return MARKER + "\nconnections = [\n" + "\n".join(lines) + "\n]\n"


def render(text: str, path: Path | str = "<config>") -> str:
    """``text`` with its ``connections = [...]`` block replaced by :func:`connections_block`.

    Parameters
    ----------
    text : str
        A config's TOML text.
    path : pathlib.Path or str, optional
        The config's file, named in the error.

    Returns
    -------
    text : str
        The same text with the derived block.

    Raises
    ------
    ValueError
        When ``text`` has no ``connections = [`` ... ``]`` block (each on a line of its own) or
        more than one.
    """
    found = _BLOCK.findall(text)
    if len(found) != 1:
        raise ValueError(
            f"{path}: expected one 'connections = [' ... ']' block, found {len(found)}"
        )
    return _BLOCK.sub(lambda _: connections_block(), text)


def configs(root: Path = ROOT) -> list[Path]:
    """The HRI configs (:data:`CONFIG_GLOB`), sorted.

    Parameters
    ----------
    root : pathlib.Path, optional
        Repository root (default: this checkout's).

    Returns
    -------
    paths : list of pathlib.Path
        The config files.
    """
    return sorted(root.glob(CONFIG_GLOB))


def stale(root: Path = ROOT) -> list[Path]:
    """The HRI configs whose connections differ from the derived block.

    Parameters
    ----------
    root : pathlib.Path, optional
        Repository root (default: this checkout's).

    Returns
    -------
    paths : list of pathlib.Path
        The configs :func:`main` would rewrite.

    Raises
    ------
    ValueError
        When a config has no connections block (naming the file).
    """
    out = []
    for path in configs(root):
        text = path.read_text(encoding="utf-8")
        if render(text, path) != text:
            out.append(path)
    return out


def main(argv: list[str] | None = None) -> int:
    """Rewrite (or with ``--check``, check) the connections of every HRI config.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    code : int
        0 when every config is up to date (written, or found so by ``--check``), 1 when
        ``--check`` found a stale one, 2 for a config without a connections block.
    """
    parser = argparse.ArgumentParser(
        prog="python -m cosim.hri_configs", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if stale")
    parser.add_argument("--root", type=Path, default=ROOT, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    try:
        paths = stale(args.root)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for path in paths:
        name = path.relative_to(args.root)
        if args.check:
            print(f"{name}: connections differ from controllers.monolithic.CONNECTIONS; "
                  f"run {COMMAND}", file=sys.stderr)
            continue
        path.write_text(render(path.read_text(encoding="utf-8"), path), encoding="utf-8")
        print(f"wrote {name}")
    return 1 if args.check and paths else 0


if __name__ == "__main__":
    sys.exit(main())
