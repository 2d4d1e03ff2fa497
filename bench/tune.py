"""Throughput of the batch execution layer: flights per minute on the pool (1, 2 workers) and on
a Dask LocalCluster (2 workers), the same jobs side by side, and whether they agree bit for bit
(design.md §7.3).

    python bench/tune.py [--flights 16] [--duration 30] [--rounds 9] [--dask-defaults]
                         [--out bench/results/tune.json]

A round flies the same batch on each of the three backends: FLIGHTS paper-path flights of
DURATION s in paper wind, EKF feedback, seeds 1..FLIGHTS. Each backend is started afresh, then
warmed (rounds of one 1 s flight per worker, each holding its worker 1 s, until every worker
process has flown: process start, imports and the numba cache load are not what a long campaign
pays per flight), then timed. The backends' order rotates from round to round, so that a drift
of the machine's speed (2 cores shared with whatever else runs) falls on each in turn. Nine
rounds by default: the median of five still moved by ±6 % from run to run on this machine.

Reported: every round's figures; per backend the median flights per minute; and the two ratios
(pool 2 over pool 1, Dask 2 over pool 2) as the median of the per-round ratios, each taken
between runs a few seconds apart. ``identical_across_backends`` compares every flight summary
except its wall time, over all rounds. The machine's load average is recorded: the figures are
only comparable on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

from gcs_scripts.batch.executor import DASK_CONFIG, DaskBackend, PoolBackend
from gcs_scripts.batch.jobs import FlightJob, run_flight, warm_up

BACKENDS = {
    "pool_1": (lambda: PoolBackend(1), 1),
    "pool_2": (lambda: PoolBackend(2), 2),
    "dask_2": (lambda: DaskBackend("local", 2), 2),
}
#: With --dask-defaults: the same LocalCluster with Dask's own settings instead of
#: DASK_CONFIG, to show what those settings are worth.
DASK_DEFAULTS = ("dask_2_dask_defaults", (lambda: DaskBackend("local", 2, config={}), 2))


def _strip(results):
    return [None if not r.ok else {k: v for k, v in r.value.items() if k != "wall_time_s"} for r in results]


def measure(backend, jobs, workers: int) -> tuple[float, list]:
    """Flights per minute of ``jobs`` on a warmed ``backend``, and the flights' summaries."""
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


def rotation(names: list[str], k: int) -> list[str]:
    """Round ``k``'s order: the backends rotated by ``k``."""
    k %= len(names)
    return names[k:] + names[:k]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=16)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--out", type=Path, default=Path("bench/results/tune.json"))
    ap.add_argument("--dask-defaults", action="store_true",
                    help="also fly a LocalCluster with Dask's default settings (a fourth backend)")
    a = ap.parse_args(argv)
    backends = dict(BACKENDS)
    if a.dask_defaults:
        backends[DASK_DEFAULTS[0]] = DASK_DEFAULTS[1]
    jobs = [FlightJob(case="paper", wind="paper", feedback="ekf", seed=s, duration_s=a.duration)
            for s in range(1, a.flights + 1)]
    names = list(backends)
    rounds: list[dict[str, float]] = []
    first: dict[str, list] = {}
    identical = True
    load0 = os.getloadavg()
    for k in range(a.rounds):
        fpm: dict[str, float] = {}
        for name in rotation(names, k):
            make, workers = backends[name]
            with make() as backend:
                fpm[name], out = measure(backend, jobs, workers)
            identical &= first.setdefault("summaries", out) == out
        rounds.append({n: fpm[n] for n in names})
        print(f"round {k + 1}: " + ", ".join(f"{n} {fpm[n]:.1f}" for n in names) + " flights/min", flush=True)
    med = {n: statistics.median(r[n] for r in rounds) for n in names}
    scaling = statistics.median(r["pool_2"] / r["pool_1"] for r in rounds)
    dask_ratio = statistics.median(r["dask_2"] / r["pool_2"] for r in rounds)
    extra = {}
    if a.dask_defaults:
        extra["dask_2_dask_defaults_over_pool_2"] = statistics.median(
            r[DASK_DEFAULTS[0]] / r["pool_2"] for r in rounds)
    rec = {
        "flights_per_min": med,
        "identical_across_backends": identical,
        "scaling_pool_2_over_1": scaling,
        "dask_2_over_pool_2": dask_ratio,
        "targets": {"scaling_min": 1.8, "dask_within": 0.10,
                    "met": scaling >= 1.8 and abs(dask_ratio - 1.0) <= 0.10},
        **extra,
        "dask_config": DASK_CONFIG,
        "rounds": rounds,
        "flights": a.flights, "duration_s": a.duration, "case": "paper", "wind": "paper", "feedback": "ekf",
        "cores": os.cpu_count(), "loadavg_before": load0, "loadavg_after": os.getloadavg(),
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(rec, indent=2) + "\n")
    print(f"median of {a.rounds} rounds: scaling 1 -> 2 workers {scaling:.2f}x, Dask/pool {dask_ratio:.2f}, "
          f"identical across backends: {identical}; {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
