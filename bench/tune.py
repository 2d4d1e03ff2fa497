"""Throughput of the batch execution layer: flights per minute on the pool (1, 2 workers) and on
a Dask LocalCluster (2 workers), the same jobs side by side, and whether they agree bit for bit
(design.md §7.3).

    python bench/tune.py [--flights 16] [--duration 30] [--out bench/results/tune.json]

Each backend first warms every worker with a short flight (rounds of one 1 s flight per worker,
each holding its worker 1 s, until every worker process has flown: process start, imports and the
numba cache load are not what a long campaign pays per flight), then the timed batch: FLIGHTS paper-path
flights of DURATION s in paper wind, EKF feedback, seeds 1..FLIGHTS. ``identical_across_backends``
compares every flight summary except its wall time. The machine's load average is recorded:
the figures are only comparable on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from gcs_scripts.batch.executor import DaskBackend, PoolBackend
from gcs_scripts.batch.jobs import FlightJob, run_flight, warm_up


def _strip(results):
    return [None if not r.ok else {k: v for k, v in r.value.items() if k != "wall_time_s"} for r in results]


def measure(backend, jobs, workers: int) -> tuple[float, list]:
    warm = [FlightJob(case="paper", wind="paper", seed=100 + i, duration_s=1.0) for i in range(workers)]
    pids: set[int] = set()
    for _round in range(6):  # until every worker has flown once
        pids |= {r.value for r in backend.run(warm_up, warm) if r.ok}
        if len(pids) >= workers:
            break
    t0 = time.perf_counter()
    res = backend.run(run_flight, jobs)
    wall = time.perf_counter() - t0
    return len(jobs) / wall * 60.0, _strip(res)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=16)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--out", type=Path, default=Path("bench/results/tune.json"))
    a = ap.parse_args(argv)
    jobs = [FlightJob(case="paper", wind="paper", feedback="ekf", seed=s, duration_s=a.duration)
            for s in range(1, a.flights + 1)]
    fpm, outs = {}, {}
    load0 = os.getloadavg()
    for name, make, w in (("pool_1", lambda: PoolBackend(1), 1), ("pool_2", lambda: PoolBackend(2), 2),
                          ("dask_2", lambda: DaskBackend("local", 2), 2)):
        with make() as backend:
            fpm[name], outs[name] = measure(backend, jobs, w)
        print(f"{name}: {fpm[name]:.1f} flights/min", flush=True)
    identical = outs["pool_1"] == outs["pool_2"] == outs["dask_2"]
    rec = {
        "flights_per_min": fpm,
        "identical_across_backends": identical,
        "scaling_pool_2_over_1": fpm["pool_2"] / fpm["pool_1"],
        "dask_2_over_pool_2": fpm["dask_2"] / fpm["pool_2"],
        "flights": a.flights, "duration_s": a.duration, "case": "paper", "wind": "paper", "feedback": "ekf",
        "cores": os.cpu_count(), "loadavg_before": load0, "loadavg_after": os.getloadavg(),
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(rec, indent=2) + "\n")
    print(f"scaling 1 -> 2 workers {rec['scaling_pool_2_over_1']:.2f}x, "
          f"Dask/pool {rec['dask_2_over_pool_2']:.2f}, "
          f"identical across backends: {identical}; {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
