"""The five Python FMUs in one fmpy process, in any order, where robocosim is the checkout and
where it is installed from its wheel.

Each FMU imports its bundled code under a package of its own (``fmus.vendor``), so what ran
before it in the process (another FMU, the same FMU from a deleted folder, an installed
robocosim) cannot change it. The truth: every FMU's outputs in every arrangement are bit for
bit those of that FMU run alone in a process of its own. Arrangements (tests/fmus/
one_process_runner.py, each job in a fresh process forked from one that imported only fmpy,
numpy and casadi): every ordered pair, all five in sequence and back (each FMU again after its
folder was deleted), and all five extracted once and instantiated twice each, the ten
instances live at once and stepped in turn.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

RUNNER = Path(__file__).with_name("one_process_runner.py")
ROOT = Path(__file__).resolve().parents[2]
NAMES = ("Human", "RobotPlant", "ImpedanceController", "TrajectoryController", "JointDisturbance")


def _plan(paths: dict[str, str]) -> list[tuple[dict, tuple[str, ...]]]:
    """The jobs, each with the FMU names of its results in order; the first ten are the
    references (each FMU alone, through fmpy.simulate_fmu and through the runner's stepping)."""
    jobs = [({"sequence": [paths[n]]}, (n,)) for n in NAMES]
    jobs += [({"alone": paths[n]}, (n,)) for n in NAMES]
    for a, b in itertools.permutations(NAMES, 2):
        jobs.append(({"sequence": [paths[a], paths[b]]}, (a, b)))
    there_and_back = NAMES + NAMES[::-1]  # each FMU again after its folder was deleted
    jobs.append(({"sequence": [paths[n] for n in there_and_back]}, there_and_back))
    interleaved = tuple(n for n in NAMES for _ in range(2))
    jobs.append(({"interleaved": [paths[n] for n in NAMES], "copies": 2}, interleaved))
    return jobs


def _run(python: Path, paths: dict[str, str], cwd: Path, tmp: Path, env=None) -> None:
    jobs = _plan(paths)
    plan = tmp / "plan.json"
    plan.write_text(json.dumps([job for job, _ in jobs]))
    proc = subprocess.run(
        [str(python), str(RUNNER), str(plan)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    outcomes = json.loads(line[len("RESULT ") :])
    failed = [
        f"{' then '.join(names)}: {outcome['error'][-600:]}"
        for (_, names), outcome in zip(jobs, outcomes, strict=True)
        if "error" in outcome
    ]
    assert not failed, "\n".join(failed)
    n = len(NAMES)
    simulated = {jobs[k][1][0]: outcomes[k]["ok"][0] for k in range(n)}
    stepped = {jobs[k][1][0]: outcomes[k]["ok"][0] for k in range(n, 2 * n)}
    for name in NAMES:
        assert len(simulated[name]) == 4 and any(v != 0.0 for v in simulated[name][-1][1:])
        assert len(stepped[name]) == 4 and stepped[name][-1][1:] != stepped[name][0][1:]
    for (job, names), outcome in zip(jobs[2 * n :], outcomes[2 * n :], strict=True):
        reference = simulated if "sequence" in job else stepped
        for k, (name, result) in enumerate(zip(names, outcome["ok"], strict=True)):
            assert result == reference[name], f"{' then '.join(names)}: run {k + 1} differs"


@pytest.fixture(scope="module")
def fmu_paths(built_fmus) -> dict[str, str]:
    missing = [n for n in NAMES if n not in built_fmus]
    if missing:
        pytest.skip(f"FMUs not built: {missing}")
    return {n: str(built_fmus[n]) for n in NAMES}


def test_every_order_in_one_process_from_the_checkout(fmu_paths, tmp_path):
    # run from the repository: its packages are importable as in a clone
    _run(Path(sys.executable), fmu_paths, ROOT, tmp_path)


def test_every_order_in_one_process_where_robocosim_is_installed_from_its_wheel(
    fmu_paths, installed, tmp_path
):
    probe = subprocess.run(
        [str(installed.python), "-c", "import fmus; print(fmus.__file__)"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=installed.env(),
        check=True,
    )
    assert str(installed.python.parents[1]) in probe.stdout  # the wheel's robocosim
    _run(installed.python, fmu_paths, tmp_path, tmp_path, installed.env())
