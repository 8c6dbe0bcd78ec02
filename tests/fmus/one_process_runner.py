"""Run Python FMUs with fmpy several to a process: ``python one_process_runner.py PLAN.json``.

Run by ``tests/fmus/test_fmus_one_process.py`` with the interpreter of the environment under
test; imports nothing of robocosim or of the tests. This process imports fmpy, numpy and
casadi, then runs every job of the plan in a child forked from it, so each job starts in a
process where no FMU has run yet. A job is a list of FMU files:

- ``{"sequence": [a, b, ...]}``: ``fmpy.simulate_fmu`` on each in turn (each run extracts the
  FMU to a new temporary folder and deletes it afterwards);
- ``{"interleaved": [a, b, ...], "copies": k}``: each FMU extracted once and instantiated
  ``k`` times, all instances live at once and stepped in turn, step by step;
- ``{"alone": a}``: the stepping of ``interleaved`` on one instance of ``a``.

Prints ``RESULT <json>``: per job, ``{"ok": [result per run or instance]}`` or ``{"error":
"..."}``. A result is the rows ``[t, outputs...]`` at t = 0, 0.01, 0.02, 0.03 s.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import traceback

import casadi  # noqa: F401  (imported by the host before any FMU, as a Python host may)
import numpy  # noqa: F401
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

STOP, STEP = 0.03, 0.01


def sequence(paths: list[str]) -> list:
    out = []
    for path in paths:
        rows = simulate_fmu(path, stop_time=STOP, output_interval=STEP)
        out.append([[float(v) for v in row] for row in rows])
    return out


def interleaved(paths: list[str], copies: int) -> list:
    instances = []
    folders = []
    for path in paths:
        md = read_model_description(path)
        folder = extract(path)
        folders.append(folder)
        outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        for k in range(copies):
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=folder,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"{md.modelName}_{k}",
            )
            fmu.instantiate()
            instances.append((fmu, outputs))
    rows: list[list] = [[] for _ in instances]
    for fmu, _ in instances:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
    n = round(STOP / STEP)
    for k in range(n + 1):
        t = k * STEP
        for j, (fmu, outputs) in enumerate(instances):
            rows[j].append([t, *fmu.getReal(outputs)])
            if k < n:
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
    for fmu, _ in instances:
        fmu.terminate()
        fmu.freeInstance()
    for folder in folders:
        shutil.rmtree(folder, ignore_errors=True)
    return rows


def run(job: dict) -> list:
    if "sequence" in job:
        return sequence(job["sequence"])
    if "interleaved" in job:
        return interleaved(job["interleaved"], job.get("copies", 1))
    return interleaved([job["alone"]], 1)


def in_child(job: dict) -> dict:
    """``run(job)`` in a forked child; its outcome."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, report through the pipe, leave without cleanup
        os.close(read_end)
        try:
            outcome = {"ok": run(job)}
        except BaseException:
            outcome = {"error": traceback.format_exc()}
        with os.fdopen(write_end, "w") as pipe:
            json.dump(outcome, pipe)
        os._exit(0)
    os.close(write_end)
    with os.fdopen(read_end) as pipe:
        text = pipe.read()
    _, status = os.waitpid(pid, 0)
    if not text:
        return {"error": f"the child died (wait status {status})"}
    return json.loads(text)


if __name__ == "__main__":
    with open(sys.argv[1], encoding="utf-8") as f:
        plan = json.load(f)
    print("RESULT", json.dumps([in_child(job) for job in plan]))
