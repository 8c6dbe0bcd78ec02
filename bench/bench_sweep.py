"""Sweep throughput on a Dask LocalCluster: runs per second with 1 and 2 workers, their ratio,
and the resident memory (RSS) of each worker process.

    python bench/bench_sweep.py [--kind calibration|hri] [--runs N] [--repeats R]

Each configuration starts its own LocalCluster (not timed), runs a warm-up sweep of one run per
worker (imports, CasADi function builds: not timed), then times a sweep of N fresh runs (distinct
seeds / parameters, so nothing is skipped) from submission to the last summary row and plot.
1 and 2 workers are measured interleaved, ``--repeats`` times, and the best of each is printed
(the 2 cores are shared with other jobs). Figures are printed, not asserted.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from cosim.sweep.dask_sweep import _local_cluster, run_sweep
from cosim.sweep.spec import load_sweep

SWEEPS = {
    "calibration": """
[sweep]
kind = "calibration"
[base]
poses = 30
sigma = 1e-5
[grid]
seed = {seeds}
""",
    "hri": """
[sweep]
kind = "hri"
[base]
stop_time = 6.0
[grid]
disturbance_scale = {values}
""",
}


def _spec(folder: Path, kind: str, n: int, offset: int):
    if kind == "calibration":
        text = SWEEPS[kind].format(seeds=list(range(offset, offset + n)))
    else:
        text = SWEEPS[kind].format(values=[0.5 + 0.5 * k / max(1, n - 1) for k in range(n)])
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{kind}_{offset}_{n}.toml"
    path.write_text(text, encoding="utf-8")
    return load_sweep(path)


def _rss() -> int:
    import psutil

    return psutil.Process().memory_info().rss


def measure(kind: str, workers: int, n: int, folder: Path) -> dict:
    """Runs per second (whole sweep; runs only), busy workers, worker RSS [B], failures."""
    from distributed import Client

    cluster = _local_cluster(workers, ":0")
    client = Client(cluster)
    try:
        base = 1000 * workers
        warm = run_sweep(
            _spec(folder, kind, workers, base),
            folder / f"warm{workers}",
            client=client,
            progress=False,
        )
        t0, t_submit = time.perf_counter(), time.time()
        rep = run_sweep(
            _spec(folder, kind, n, base + workers),
            folder / f"timed{workers}",
            client=client,
            progress=False,
        )
        dt = time.perf_counter() - t0
        assert rep.submitted == n and warm.submitted == workers
        runs_done = max(s["finished_at"] for s in rep.statuses) - t_submit
        busy = sum(s["wall_time_s"] for s in rep.statuses) / runs_done
        rss = sorted(client.run(_rss).values())
        return {
            "rate": n / dt,
            "runs_rate": n / runs_done,
            "busy": busy,
            "rss": rss,
            "failed": rep.failed,
            "mean_run_s": sum(s["wall_time_s"] for s in rep.statuses) / n,
        }
    finally:
        client.close()
        cluster.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", choices=sorted(SWEEPS), default="calibration")
    ap.add_argument("--runs", type=int, default=None, help="timed runs per configuration")
    ap.add_argument("--repeats", type=int, default=2, help="interleaved repetitions (best)")
    args = ap.parse_args()
    n = args.runs or (24 if args.kind == "calibration" else 8)
    with tempfile.TemporaryDirectory(prefix="bench_sweep_") as tmp:
        best: dict[int, dict] = {}
        for rep in range(args.repeats):  # interleaved, best of each: the machine is shared
            for w in (1, 2):
                m = measure(args.kind, w, n, Path(tmp) / f"r{rep}")
                if w not in best or m["runs_rate"] > best[w]["runs_rate"]:
                    best[w] = m
        for w, m in best.items():
            mib = ", ".join(f"{r / 2**20:.0f}" for r in m["rss"])
            print(
                f"{args.kind}: {w} worker(s): {n} runs ({m['failed']} failed): "
                f"{m['rate']:.2f} runs/s with summary and plots, {m['runs_rate']:.2f} runs/s "
                f"to the last run; {m['mean_run_s']:.3f} s per run, {m['busy']:.2f} workers "
                f"busy on average; worker RSS {mib} MiB"
            )
        print(
            f"{args.kind}: 2 workers / 1 worker (best of {args.repeats}): "
            f"{best[2]['rate'] / best[1]['rate']:.2f} (whole sweep), "
            f"{best[2]['runs_rate'] / best[1]['runs_rate']:.2f} (runs only)"
        )


if __name__ == "__main__":
    main()
