"""Determinism check for restructurings: digests of the paper flight, UDP and in-process.

A restructuring must leave behaviour bit-identical (docs/decisions.md). This flies the paper
path with paper wind and EKF feedback, seed 1, twice over:

* **UDP**: both processes in lockstep (:class:`gcs_scripts.session.SitlPair`) flown by the
  case script; the plant's ground-truth CSV (every float64 by ``repr``) is hashed row by row;
* **in-process**: :func:`gcs_scripts.inprocess.fly_in_process`; every recorded array except
  the wall-clock timings is hashed.

``python bench/determinism.py --out DIR`` writes ``DIR/determinism.json`` (the digests, row
counts and RMSE) and the truth CSV. Run it before and after a change and compare the JSONs:
``python bench/determinism.py --compare A.json B.json`` exits 1 on any difference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

_WALL_FIELDS = ("core_us", "plant_us", "wall_time_s")


def _udp(out: Path, duration_s: float | None) -> dict:
    from gcs_scripts.cases import run_case
    from gcs_scripts.flight import FlightPlan
    from gcs_scripts.session import SitlPair

    truth = out / "truth-udp.csv"
    pair = SitlPair(wind="paper", seed=1, speed="max", feedback="ekf", params_values={}, truth_log=truth)
    with pair:
        result = run_case("paper", connect_str=pair.api_connect, timeout_s=120.0, plan=FlightPlan(),
                          truth_csv=str(truth), duration_s=duration_s, progress=None)
    rows = truth.read_text().splitlines()
    return {"truth_rows": len(rows) - 1, "truth_sha256": hashlib.sha256("\n".join(rows).encode()).hexdigest(),
            "rmse": {k: float(v) for k, v in result.rmse.items()} if hasattr(result, "rmse") else None}


def _inprocess(duration_s: float | None) -> dict:
    from gcs_scripts.inprocess import fly_in_process

    res = fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=duration_s)
    h = hashlib.sha256()
    names = []
    for name, value in sorted(vars(res).items()):
        if name in _WALL_FIELDS or not isinstance(value, np.ndarray):
            continue
        names.append(name)
        h.update(name.encode())
        h.update(np.ascontiguousarray(value).tobytes())
    pos_err = res.pos - res.pos_d
    return {"arrays": names, "steps": int(res.t.size), "sha256": h.hexdigest(),
            "rmse_pos": [float(x) for x in np.sqrt(np.mean(pos_err ** 2, axis=0))]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench/results/determinism"))
    ap.add_argument("--duration", type=float, default=None, help="path time [s] (default: the full 150 s)")
    ap.add_argument("--only", choices=("udp", "inprocess"), default=None)
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.compare)
        same = all(a.get(k) == b.get(k) for k in ("udp", "inprocess") if k in a and k in b)
        print("identical" if same else "DIFFERENT")
        return 0 if same else 1
    args.out.mkdir(parents=True, exist_ok=True)
    report = {}
    if args.only in (None, "inprocess"):
        report["inprocess"] = _inprocess(args.duration)
    if args.only in (None, "udp"):
        report["udp"] = _udp(args.out, args.duration)
    (args.out / "determinism.json").write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
