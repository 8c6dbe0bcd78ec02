"""The papers are named by their authors and year (or, where those are unknown, by their
method), as docs/papers.md lists them, in every tracked file and in what the FMUs tell every FMI
tool; the benchmarks say what a figure means rather than calling it a target."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUMBERED = re.compile(r"\bseeds?[ _-]?00[0-2]", re.I)


def tracked() -> list[Path]:
    try:
        out = subprocess.run(
            ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / name for name in out.splitlines() if (ROOT / name).is_file()]


def test_no_tracked_file_names_a_paper_by_number():
    found = []
    for path in tracked():
        if NUMBERED.search(str(path.relative_to(ROOT))):
            found.append(str(path.relative_to(ROOT)))
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        for k, line in enumerate(text.splitlines(), start=1):
            if NUMBERED.search(line):
                found.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()[:80]}")
    assert found == []


def test_fmu_descriptions_name_the_papers_by_authors():
    from fmus.controller_ports import SPECS

    for spec in SPECS.values() if isinstance(SPECS, dict) else SPECS:
        assert not NUMBERED.search(spec.description), spec.name
        for port in spec.ports:
            assert not NUMBERED.search(port.description), (spec.name, port.name)


def test_the_benchmarks_print_what_a_figure_means_not_a_target():
    for path in sorted((ROOT / "bench").glob("*.py")):
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            assert not re.search(r"\btargets?\b\s*[:<>≤≥]|\btargets?:", line, re.I), (
                f"{path.name}:{k}: {line.strip()}"
            )
