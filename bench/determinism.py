"""Determinism check for restructurings: digests of the paper flight, UDP and in-process.

A restructuring must leave behaviour bit-identical (docs/decisions.md). This flies the paper
path with paper wind and EKF feedback, seed 1, twice over:

* **UDP**: both processes in lockstep (:class:`gcs_scripts.flight.launch.SitlPair`) flown by the
  case script; the plant's ground-truth CSV (every float64 by ``repr``) is kept. The plant goes
  on stepping for a few steps after the script has finished (until the pair is closed), so two
  runs are compared row by row over the steps both simulated (which must reach past the end
  of the path), and the script's phase times and RMSE must be equal;
* **in-process**: :func:`gcs_scripts.flight.inprocess.fly_in_process`; every recorded array except
  the wall-clock timings is hashed.

``python bench/determinism.py --out DIR`` writes ``DIR/determinism.json`` (the in-process
digest, one digest per array, the truth CSV's path and row count) and the truth CSV. Run it
before and after a change and compare: ``python bench/determinism.py --compare A.json B.json``
exits 1 on any difference. A change that *adds* a recorded array or a truth-log column (a new
signal, e.g. the blade pitches) is compared on what both runs recorded: every array both have
must be identical, and the truth logs identical over the columns both have; the added ones
are named in the output.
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
    from gcs_scripts.flight.cases import run_case
    from gcs_scripts.flight.launch import SitlPair
    from gcs_scripts.flight.plan import FlightPlan

    truth = out / "truth-udp.csv"
    pair = SitlPair(wind="paper", seed=1, speed="max", feedback="ekf", params_values={}, truth_log=truth)
    with pair:
        result = run_case("paper", connect_str=pair.api_connect, timeout_s=120.0, plan=FlightPlan(),
                          truth_csv=str(truth), duration_s=duration_s, progress=None)
    rows = truth.read_text().splitlines()
    return {"truth_csv": str(truth.resolve()), "truth_rows": len(rows) - 1,
            "times_ms": {k: int(v) for k, v in vars(result.times).items()},
            "rmse": {k: float(v) for k, v in result.score.rmse.items()}}


def _compare_udp(a: dict, b: dict) -> str | None:
    """None if the two truth logs agree over every step both simulated, else what differs."""
    ra = Path(a["truth_csv"]).read_text().splitlines()
    rb = Path(b["truth_csv"]).read_text().splitlines()
    n = min(len(ra), len(rb))
    ha, hb = ra[0].split(","), rb[0].split(",") if rb else []
    common = [c for c in ha if c in hb]
    ia, ib = [ha.index(c) for c in common], [hb.index(c) for c in common]
    for i in range(1, n):
        if ra[i] != rb[i]:
            fa, fb = ra[i].split(","), rb[i].split(",")
            if [fa[k] for k in ia] != [fb[k] for k in ib]:
                return f"truth logs differ at row {i} (t = {fa[0]} s)"
    # row 0 is the header, row k the step at t = (k - 1) * 10 ms
    need = max(a["times_ms"]["path_end_ms"], b["times_ms"]["path_end_ms"]) // 10 + 1
    if n <= need:
        return f"a truth log ends at row {n - 1}, before the end of the path (row {need})"
    if a["times_ms"] != b["times_ms"]:
        return f"phase times differ: {a['times_ms']} vs {b['times_ms']}"
    if a["rmse"] != b["rmse"]:
        return f"scores differ: {a['rmse']} vs {b['rmse']}"
    return None


def _inprocess(duration_s: float | None) -> dict:
    from gcs_scripts.flight.inprocess import fly_in_process

    res = fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=duration_s)
    h = hashlib.sha256()
    names = []
    digests = {}
    for name, value in sorted(vars(res).items()):
        if name in _WALL_FIELDS or not isinstance(value, np.ndarray):
            continue
        names.append(name)
        data = np.ascontiguousarray(value).tobytes()
        h.update(name.encode())
        h.update(data)
        digests[name] = hashlib.sha256(data).hexdigest()
    pos_err = res.pos - res.pos_d
    return {"arrays": names, "steps": int(res.t.size), "sha256": h.hexdigest(), "digests": digests,
            "rmse_pos": [float(x) for x in np.sqrt(np.mean(pos_err ** 2, axis=0))]}


def _compare_inprocess(a: dict, b: dict) -> tuple[str | None, list[str]]:
    """(what differs or None, the arrays only one run recorded)."""
    if "digests" not in a or "digests" not in b:
        return (None if a == b else "in-process flight records differ"), []
    da, db = a["digests"], b["digests"]
    only = sorted(set(da) ^ set(db))
    bad = sorted(k for k in set(da) & set(db) if da[k] != db[k])
    if bad:
        return f"in-process arrays differ: {', '.join(bad)}", only
    if a["steps"] != b["steps"] or a["rmse_pos"] != b["rmse_pos"]:
        return "in-process flight records differ (steps or scores)", only
    return None, only


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench/results/determinism"))
    ap.add_argument("--duration", type=float, default=None, help="path time [s] (default: the full 150 s)")
    ap.add_argument("--only", choices=("udp", "inprocess"), default=None)
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("A", "B"))
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.loads(p.read_text()) for p in args.compare)
        problems = []
        if "inprocess" in a and "inprocess" in b:
            why, only = _compare_inprocess(a["inprocess"], b["inprocess"])
            if why:
                problems.append(why)
            if only:
                print(f"recorded by one run only (not compared): {', '.join(only)}")
        if "udp" in a and "udp" in b:
            ha = Path(a["udp"]["truth_csv"]).read_text().split("\n", 1)[0].split(",")
            hb = Path(b["udp"]["truth_csv"]).read_text().split("\n", 1)[0].split(",")
            if ha != hb:
                only = ", ".join(sorted(set(ha) ^ set(hb)))
                print(f"truth-log columns of one run only (not compared): {only}")
        if "udp" in a and "udp" in b:
            why = _compare_udp(a["udp"], b["udp"])
            if why:
                problems.append(why)
        print("identical" if not problems else "DIFFERENT: " + "; ".join(problems))
        return 0 if not problems else 1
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
