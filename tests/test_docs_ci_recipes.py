"""README.md's CI recipes (GitHub Actions, GitLab CI) run as written and leave the JUnit files
their CI reads.

Each recipe's commands run in order in a scratch folder that sees the repository's
``configs/``, ``build/`` and ``.venv/``, after ``ref/hri_kr5.csv`` was written the way the README
says (an earlier run's ``results.csv``). ``make`` lines (the setup) are left out, and every
``robocosim run`` gets ``--stop-time 0.05`` (the recipe's 12 s run on the Python FMUs would take
minutes). Truth: a run compared with an earlier run of the same config agrees (the master is
deterministic), and every JUnit file the recipe names is a JUnit ``testsuite`` document.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

yaml = pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```yaml\n(.*?)^```", re.S | re.M)
STOP = ["--stop-time", "0.05"]

pytestmark = [
    pytest.mark.fmu,
    pytest.mark.skipif(
        not (ROOT / "build" / "fmus" / "RobotPlant.fmu").is_file(), reason="needs `make fmus`"
    ),
]


def recipes() -> dict[str, tuple[list[str], list[str]]]:
    """Per CI system: (commands, JUnit files it reports) of README.md's YAML blocks."""
    found = {}
    for block in BLOCK.findall((ROOT / "README.md").read_text(encoding="utf-8")):
        data = yaml.safe_load(block)
        if "jobs" in data:  # GitHub Actions
            steps = [s for job in data["jobs"].values() for s in job["steps"]]
            commands = [s["run"] for s in steps if "run" in s]
            junit = [w for c in commands for w in _junit_files(c)]
            found["github"] = (commands, junit)
        else:  # GitLab CI: one job
            (job,) = data.values()
            reports = job.get("artifacts", {}).get("reports", {}).get("junit", [])
            found["gitlab"] = (job["script"], list(reports))
    return found


def _junit_files(command: str) -> list[str]:
    words = shlex.split(command)
    return [words[k + 1] for k, w in enumerate(words) if w == "--junit"]


def test_the_readme_has_both_recipes_and_each_reports_junit():
    found = recipes()
    assert set(found) == {"github", "gitlab"}
    for commands, junit in found.values():
        assert junit and any("robocosim run" in c for c in commands)


@pytest.mark.parametrize("system", ["github", "gitlab"])
def test_ci_recipe_runs_and_writes_its_junit_files(system, tmp_path):
    commands, junit = recipes()[system]
    for name in ("configs", "build", ".venv"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    first = [str(ROOT / ".venv" / "bin" / "robocosim"), "run", "configs/hri_kr5.toml", *STOP]
    done = subprocess.run([*first, "--out", "out/first"], cwd=tmp_path, capture_output=True)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    (tmp_path / "ref").mkdir()
    shutil.copy(tmp_path / "out" / "first" / "results.csv", tmp_path / "ref" / "hri_kr5.csv")
    shutil.rmtree(tmp_path / "out")
    for command in commands:
        words = shlex.split(command)
        if words[0] == "make":
            continue
        if words[1:2] == ["run"]:
            words += STOP
        done = subprocess.run(words, cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{command}: {done.stderr[-2000:]}"
    for path in junit:
        root = ET.parse(tmp_path / path).getroot()
        assert root.tag == "testsuite", path
    compare = ET.parse(tmp_path / "out" / "compare.xml").getroot()
    assert int(compare.get("tests")) > 0 and compare.get("failures") == "0"
