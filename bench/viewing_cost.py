"""What the 3-D viewer costs an in-process flight (design.md §7.5): the real-time factor with and
without viewing, side by side in one run.

Each round flies the same in-process case twice, each flight in a fresh process (one recording
per process, as a user's; after a 2 s warm-up flight) (:func:`gcs_scripts.flight.inprocess.fly_in_process`,
EKF feedback, seed 1), once plain and once observed by the viewer
(:class:`gcs_scripts.view.feeds.InProcessFeed` into a :class:`gcs_scripts.view.stream.FlightView`
writing a recording file, or with ``--serve`` also serving the web viewer on loopback), the
order swapped every round, so machine-load changes hit both alike. Each flight's real-time
factor is its simulated path time over the wall time of its loop (``wall_time_s``); the cost of
a round is ``1 - RTF_view / RTF_plain`` and the pass criterion is the median over the rounds.
The CPU time of the whole process during each flight (every thread, so Rerun's own encoder
and sinks count too) gives ``cpu_cost`` the same way, a figure the machine's load moves less.
The two flights must stay bit-identical (the viewer only reads): their true positions are compared.

Writes ``bench/results/viewing.json`` (``--out``). Requirement: viewing costs at most 10 %.

Usage::

    python bench/viewing_cost.py [--case paper] [--duration S] [--rounds N] [--serve] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(os.path.dirname(os.path.abspath(__file__))).parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs_scripts.flight.inprocess import fly_in_process  # noqa: E402
from gcs_scripts.view.feeds import InProcessFeed  # noqa: E402
from gcs_scripts.view.stream import FlightView  # noqa: E402

#: Requirement: viewing lowers the in-process real-time factor by at most this fraction.
MAX_COST = 0.10


def _fly(case: str, duration_s: float, view: FlightView | None):
    """The flight and the CPU seconds the whole process spent on it (every thread: Rerun's encoder
    and sinks included), up to the recording's last flush."""
    cpu0 = time.process_time()
    res = fly_in_process(case, wind="paper", feedback="ekf", seed=1, duration_s=duration_s,
                         observer=None if view is None else InProcessFeed(view))
    if view is not None:
        view.close()
    return res, time.process_time() - cpu0


def _one(job: tuple) -> tuple[float, float, np.ndarray]:
    """One flight in a fresh process (as a user's: one recording per process), after a 2 s
    warm-up flight (numba's cache, imports): (RTF, CPU s, true positions)."""
    case, duration_s, kind, rrd, serve, rate = job
    _fly(case, 2.0, None)
    view = None
    if kind == "view":
        opts = {} if rate is None else {"rate_hz": rate}
        view = FlightView(serve=serve, rrd_path=Path(rrd), note=lambda s: None, **opts)
    res, cpu = _fly(case, duration_s, view)
    return res.real_time_factor, cpu, res.pos


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="paper")
    ap.add_argument("--duration", type=float, default=150.0, metavar="S", help="path time per flight [s]")
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--rate", type=float, default=None, metavar="HZ",
                    help="viewer samples per simulated second (default: FlightView's)")
    ap.add_argument("--serve", action="store_true", help="also serve the web viewer (no browser attached)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "viewing.json")
    a = ap.parse_args(argv)
    rows = []
    identical = True
    ctx = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="navig8-view-bench-") as tmp, \
            ctx.Pool(1, maxtasksperchild=1) as pool:
        for k in range(a.rounds):
            order = ("plain", "view") if k % 2 == 0 else ("view", "plain")
            got = {}
            for kind in order:
                job = (a.case, a.duration, kind, str(Path(tmp) / f"r{k}.rrd"), a.serve, a.rate)
                got[kind] = pool.apply(_one, (job,))
            identical &= bool(np.array_equal(got["plain"][2], got["view"][2]))
            rtf = {kind: g[0] for kind, g in got.items()}
            cpu = {kind: g[1] for kind, g in got.items()}
            rows.append({"order": list(order), "rtf_plain": rtf["plain"], "rtf_view": rtf["view"],
                         "cost": 1.0 - rtf["view"] / rtf["plain"], "cpu_plain_s": cpu["plain"],
                         "cpu_view_s": cpu["view"], "cpu_cost": cpu["view"] / cpu["plain"] - 1.0})
            print(f"round {k + 1}: RTF plain {rtf['plain']:.1f}x, viewed {rtf['view']:.1f}x, "
                  f"cost {rows[-1]['cost']:+.1%}; CPU {cpu['plain']:.2f} s, {cpu['view']:.2f} s, "
                  f"cost {rows[-1]['cpu_cost']:+.1%}", flush=True)
        rrd_bytes = (Path(tmp) / "r0.rrd").stat().st_size if (Path(tmp) / "r0.rrd").exists() else None
    cost = float(np.median([r["cost"] for r in rows]))
    cpu_cost = float(np.median([r["cpu_cost"] for r in rows]))
    out = {"case": a.case, "path_s": a.duration, "rate_hz": a.rate, "rounds": rows, "cost_median_round": cost,
           "cpu_cost_median_round": cpu_cost,
           "rtf_plain_median": float(np.median([r["rtf_plain"] for r in rows])),
           "rtf_view_median": float(np.median([r["rtf_view"] for r in rows])),
           "serve": a.serve, "rrd_bytes": rrd_bytes, "identical": identical, "max_cost": MAX_COST,
           "pass": cost <= MAX_COST and identical, "load": os.getloadavg(),
           "machine": platform.machine(), "cpus": os.cpu_count()}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=2) + "\n")
    print(f"viewing cost (median of {a.rounds} rounds): RTF {cost:.1%}, CPU {cpu_cost:.1%} "
          f"(target <= {MAX_COST:.0%}); "
          f"flights identical: {identical}; load {os.getloadavg()[0]:.2f}; {a.out}")
    return 0 if out["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
