"""Every command, config and Python snippet of README.md and docs/ runs or validates as written.

- Every ``robocosim`` command line in a code block is parsed by the real parser; a synopsis
  (``CONFIG``, ``[--step H]``, ``dh|mdh``) must name only subcommands and options that exist.
  ``python -m MODULE`` lines: ``--help`` works and lists every option used. ``make`` lines:
  ``make -n TARGET`` knows the target.
- The commands of a ``sh`` block run in order, in a scratch folder that sees the repository's
  ``configs/`` and ``build/`` (so ``--out`` goes there), and must exit 0.
- A TOML block with ``[instances.*]`` is a co-simulation config: it validates and runs for a few
  steps; with ``[sweep]`` a sweep file: it loads; any other TOML block must parse.
- A ``python`` block executes in a fresh interpreter in the same scratch folder.
"""

from __future__ import annotations

import argparse
import re
import shlex
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from cosim import cli

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
PAGES = [p for p in PAGES if not any(part.startswith("_") for part in p.relative_to(ROOT).parts)]
BLOCK = re.compile(r"^```([^\n]*)\n(.*?)^```", re.S | re.M)
SHELL = {"sh", "bash", "shell", "console"}
#: Words that make a snippet take more than a few seconds (a simulation, a solve, a sweep).
SLOW = ("robocosim run", "robocosim calibrate", "robocosim sweep", "run_sweep(")
PLACEHOLDER = re.compile(r"^[A-Z][A-Z0-9_]*(\.[A-Za-z]+)?(=[A-Z]+)?$")


@dataclass(frozen=True)
class Snippet:
    page: Path
    line: int
    lang: str
    text: str

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"

    @property
    def slow(self) -> bool:
        flat = " ".join(command_lines(self.text)) if self.lang in SHELL else self.text
        flat = flat.replace(".venv/bin/robocosim", "robocosim")
        return any(word in flat for word in SLOW)


def snippets() -> list[Snippet]:
    out = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for m in BLOCK.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            out.append(Snippet(page, line, m.group(1).strip(), m.group(2)))
    return out


def command_lines(text: str) -> list[str]:
    """Logical lines (backslash continuations joined), comments dropped."""
    lines, current = [], ""
    for raw in text.splitlines():
        current += raw.rstrip()
        if current.endswith("\\"):
            current = current[:-1] + " "
            continue
        try:
            words = shlex.split(current, comments=True)
        except ValueError:  # not shell syntax (a CSV header, a file listing): kept as it is
            words = [current]
        if words:
            lines.append(shlex.join(words) if len(words) > 1 else words[0])
        current = ""
    return lines


def argv_of(line: str) -> tuple[str, list[str]] | None:
    """(kind, arguments) of a command we check: robocosim, python -m, make; else None."""
    try:
        words = shlex.split(line)
    except ValueError:
        return None
    if not words:
        return None
    if words[0] in ("robocosim", ".venv/bin/robocosim"):
        return "robocosim", words[1:]
    if words[0] in ("python", "python3", ".venv/bin/python") and words[1:2] == ["-m"]:
        return "python", words[2:]
    if words[0] == "make":
        return "make", words[1:]
    return None


def is_synopsis(args: list[str]) -> bool:
    return any(any(ch in w for ch in "[]|") or "..." in w or PLACEHOLDER.match(w) for w in args)


SNIPPETS = snippets()
COMMANDS = [
    pytest.param(
        s, line, id=f"{s.id}:{line.split()[0]}{' ' + line.split()[1] if ' ' in line else ''}"
    )
    for s in SNIPPETS
    if s.lang in SHELL | {""}
    for line in command_lines(s.text)
    if argv_of(line)
]


def _param(s: Snippet):
    return pytest.param(s, id=s.id, marks=[pytest.mark.slow] if s.slow else [])


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


@pytest.mark.parametrize(("snippet", "line"), COMMANDS)
def test_command_is_known(snippet, line):
    kind, args = argv_of(line)
    if kind == "make":
        done = subprocess.run(["make", "-n", *args], cwd=ROOT, capture_output=True, text=True)
        assert done.returncode == 0, f"{line}: {done.stderr}"
        return
    if kind == "python":
        module, options = args[0], [a for a in args[1:] if a.startswith("--")]
        done = subprocess.run(
            [sys.executable, "-m", module, "--help"], cwd=ROOT, capture_output=True, text=True
        )
        assert done.returncode == 0, f"{line}: {done.stderr}"
        missing = [o for o in options if o not in done.stdout]
        assert missing == [], f"{line}: options not in `python -m {module} --help`"
        return
    parser = cli.build_parser()
    if is_synopsis(args):
        sub = _subparsers(parser)
        assert args[0] in sub, f"{line}: no subcommand {args[0]!r}"
        known = set(sub[args[0]]._option_string_actions)
        used = {w.strip("[]").split("=")[0] for w in args[1:] if w.strip("[]").startswith("--")}
        assert used - known == set(), f"{line}: unknown options"
    else:
        try:
            parser.parse_args(args)
        except (cli.UserError, SystemExit) as e:
            pytest.fail(f"{line}: {e}")


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A scratch folder with the repository's configs/ and build/ in view; ``out/noise`` (the
    Python sweep example) and ``out/sweep`` (the README's) are one folder, so the second of the
    two identical sweeps resumes the first instead of repeating it."""
    ws = tmp_path_factory.mktemp("docs")
    for name in ("configs", "build"):
        (ws / name).symlink_to(ROOT / name, target_is_directory=True)
    (ws / "out" / "sweep").mkdir(parents=True)
    (ws / "out" / "noise").symlink_to(ws / "out" / "sweep", target_is_directory=True)
    return ws


@pytest.mark.parametrize("snippet", [_param(s) for s in SNIPPETS if s.lang in SHELL])
def test_shell_block_runs(snippet, workspace, monkeypatch):
    monkeypatch.chdir(workspace)
    for line in command_lines(snippet.text):
        kind, args = argv_of(line) or (None, None)
        assert kind is not None, f"{snippet.id}: {line}: not a command this test knows"
        if kind == "make":
            continue  # the Makefile's own targets (checked by test_command_is_known)
        if kind == "python":
            done = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True)
            assert done.returncode == 0, f"{line}: {done.stderr[-2000:]}"
        else:
            assert cli.main(args) == 0, line


def _write_config(snippet: Snippet, workspace: Path) -> Path:
    path = workspace / "configs-docs" / f"snippet_{snippet.line}.toml"
    path.parent.mkdir(exist_ok=True)  # its ../build is the workspace's build/
    path.write_text(snippet.text, encoding="utf-8")
    return path


@pytest.mark.parametrize("snippet", [_param(s) for s in SNIPPETS if s.lang == "toml"])
def test_toml_block_validates(snippet, workspace, tmp_path):
    data = tomllib.loads(snippet.text)  # every TOML block parses
    if "instances" in data:
        config = _write_config(snippet, workspace)
        assert cli.main(["validate", str(config)]) == 0
        out = tmp_path / "run"
        assert cli.main(["run", str(config), "--stop-time", "0.01", "--out", str(out)]) == 0
        assert (out / "results.csv").is_file()
    elif "sweep" in data:
        from cosim.sweep.spec import load_sweep

        path = tmp_path / "sweep.toml"
        path.write_text(snippet.text, encoding="utf-8")
        assert len(load_sweep(path).runs()) == 3 * 2 * 20  # grid points x samples, as the page says


@pytest.mark.parametrize("snippet", [_param(s) for s in SNIPPETS if s.lang == "python"])
def test_python_block_runs(snippet, workspace):
    done = subprocess.run(
        [sys.executable, "-c", snippet.text],
        cwd=workspace,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]


def test_synopsis_and_commands_are_told_apart():
    assert is_synopsis(["run", "CONFIG", "[--stop-time", "T]"])
    assert is_synopsis(["calibrate", "--model", "dh|mdh|poe"])
    assert not is_synopsis(["validate", "configs/hri_kr5.toml"])
    assert command_lines("a b \\\n  c  # note\n\n# only a comment\nd\n") == ["a b c", "d"]
