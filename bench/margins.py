"""Robustness margins: the paper flight with the plant alone perturbed (design.md §3.7, §7.1).

    python bench/margins.py [--quick] [--seeds 1,2,3] [--duration S] [--jobs N] [--rows motor_tau,mass]

Every flight is the project's own command, ``python -m gcs_scripts.navig8 fly paper --in-process
--wind paper --plant ... --sim ... --json ...`` (EKF feedback, the autopilot at its defaults),
one subprocess per flight (``--jobs`` at a time). The reference is the nominal plant's mean
RMSE per axis over the seeds; a grid point is *within 2×* when every seed's outcome is ``ok``
and every RMSE axis is at most twice the reference, and a *failure* when any seed's outcome is
not ``ok`` (``diverged``, ``failsafe:<kind>``, ``exception:<Type>``). For each row the table
gives the largest change within 2× (on each side of nominal for two-sided rows), the first
outside 2× and the first failure, walking away from nominal. Writes ``--out`` (JSON: every
flight, every row) and the Markdown table beside it (``.md``), and prints the table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from autopilot.model.sim_config import load_sim_config  # noqa: E402

AXES = ("x", "y", "z", "theta", "psi")
_SENSORS = load_sim_config()["sensors"]


@dataclass(frozen=True)
class Point:
    """One grid point: its label and the options of ``navig8 fly`` it adds."""

    label: str
    plant: tuple[str, ...] = ()
    sim: tuple[str, ...] = ()
    wind: str = "paper"
    side: int = 1          # -1: below nominal, +1: above (the walk's direction)
    key: float = 0.0       # distance from nominal along the walk


@dataclass
class Row:
    name: str
    title: str
    points: list[Point] = field(default_factory=list)


def _factor_row(name: str, title: str, spec: str, factors: list[float]) -> Row:
    return Row(name, title, [Point(f"×{f:g}", plant=(f"{spec}=x{f:g}",), side=-1 if f < 1 else 1,
                                   key=abs(math.log(f))) for f in factors])


def _noise(factor: float) -> tuple[str, ...]:
    return (f"sensors.gyro_noise={_SENSORS['gyro_noise'] * factor:g}",
            f"sensors.accel_noise={_SENSORS['accel_noise'] * factor:g}")


def grid(quick: bool) -> list[Row]:
    """The rows of issue table "plant change" (``quick``: fewer points per row)."""
    q = quick
    rows = [
        _factor_row("C_T", "thrust coefficients C_T (all rotors)", "C_T",
                    [0.5, 2.0, 2.5] if q else [0.5, 0.75, 1.5, 2.0, 2.25, 2.5]),
        _factor_row("mass", "mass", "mass", [1.5, 2.0, 2.2] if q else [1.2, 1.5, 1.8, 2.0, 2.2]),
        _factor_row("inertia", "inertia (all)", "inertia",
                    [0.4, 3.0, 3.5] if q else [0.3, 0.4, 0.45, 2.0, 3.0, 3.25, 3.5]),
        _factor_row("motor_tau", "motor time constant", "motor_tau",
                    [2.0, 2.5, 3.0] if q else [1.5, 2.0, 2.25, 2.5, 2.75, 3.0]),
        _factor_row("servo_tau", "servo time constant", "servo_tau",
                    [2.0, 3.0] if q else [1.5, 2.0, 2.25, 3.0, 3.5]),
        Row("imu_noise", "IMU noise (gyro and accelerometer)",
            [Point(f"×{f:g}", sim=_noise(f), key=f) for f in ([3.0] if q else [2.0, 3.0, 5.0])]),
        Row("fix_latency", "position-fix latency",
            [Point(f"{v * 1000:g} ms", sim=(f"sensors.fix_latency={v:g}",), key=v)
             for v in ([0.03, 0.04] if q else [0.02, 0.03, 0.032, 0.04, 0.1])]),
        Row("dryden", "Dryden turbulence, mean wind",
            [Point(f"{v:g} m/s", sim=(f"wind.dryden_mean={v:g}",), wind="dryden", key=v)
             for v in ([10.0, 20.0] if q else [5.0, 10.0, 15.0, 20.0, 25.0])]),
        Row("all", "everything at once: C_T ×0.9, mass ×1.2, inertia ×1.5, motor τ ×2, servo τ ×2, "
                   "IMU and fix noise ×3, Dryden 5 m/s",
            [Point("all", plant=("C_T=x0.9", "mass=x1.2", "inertia=x1.5", "motor_tau=x2", "servo_tau=x2"),
                   sim=(*_noise(3.0), f"sensors.fix_noise={_SENSORS['fix_noise'] * 3:g}",
                        "wind.dryden_mean=5"), wind="dryden", key=1.0)]),
    ]
    return rows


def fly(n: int, point: Point, seed: int, duration: float | None, out_dir: Path) -> dict:
    """Flight ``n`` through ``navig8 fly``; its result JSON (or a record of how the command failed)."""
    out = out_dir / f"flight-{n}.json"
    cmd = [sys.executable, "-m", "gcs_scripts.navig8", "fly", "paper", "--in-process", "--wind", point.wind,
           "--seed", str(seed), "--json", str(out), "--no-plots"]
    cmd += [] if duration is None else ["--duration", f"{duration:g}"]
    for p in point.plant:
        cmd += ["--plant", p]
    for s in point.sim:
        cmd += ["--sim", s]
    proc = subprocess.run(cmd, cwd=out_dir, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    if proc.returncode != 0 or not out.exists():
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        why = "no hover trim" if "no hover trim" in last else f"error:exit {proc.returncode}"
        return {"outcome": why, "error": last,
                "rmse": {k: math.nan for k in AXES}}
    return json.loads(out.read_text())


def _within(flights: list[dict], ref: dict[str, float]) -> bool:
    return all(f["outcome"] == "ok" and all(f["rmse"][k] <= 2.0 * ref[k] for k in AXES) for f in flights)


def _failed(flights: list[dict]) -> str | None:
    bad = sorted({f["outcome"] for f in flights if f["outcome"] != "ok"})
    return ", ".join(bad) if bad else None


def _worst_axis(flights: list[dict], ref: dict[str, float]) -> str:
    k = max(AXES, key=lambda a: max(f["rmse"][a] for f in flights) / ref[a])
    v = max(f["rmse"][k] for f in flights)
    unit = "m" if k in ("x", "y", "z") else "rad"
    return f"{k} {v:.3g} {unit}"


def summarise(row: Row, results: dict[Point, list[dict]], ref: dict[str, float]) -> dict:
    """Per side, walking away from nominal: the last point within 2×, the first outside, the first failure."""
    out = {"row": row.name, "title": row.title, "within": [], "outside": [], "failure": []}
    for side in (-1, 1):
        walk = sorted((p for p in row.points if p.side == side), key=lambda p: p.key)
        if not walk:
            continue
        last_in = first_out = first_fail = None
        for p in walk:
            fl = results[p]
            if first_fail is None and _failed(fl):
                first_fail = f"{p.label}: {_failed(fl)}"
            if first_out is None and not _within(fl, ref):
                first_out = f"{p.label} ({_worst_axis(fl, ref)})" if not _failed(fl) else p.label
            if first_out is None:
                last_in = p.label
        out["within"].append(last_in or "—")
        out["outside"].append(first_out or "—")
        out["failure"].append(first_fail or "—")
    return out


def markdown(summary: list[dict], seeds: list[int], duration: float | None, ref: dict[str, float]) -> str:
    path_s = "150" if duration is None else f"{duration:g}"
    lines = [f"Paper path ({path_s} s), paper wind unless noted, EKF, "
             f"in process, seeds {','.join(map(str, seeds))}; nominal mean RMSE "
             + ", ".join(f"{k} {ref[k]:.4f}" for k in AXES) + ".", "",
             "| plant change | largest within 2× | first outside 2× | first failure |", "|---|---|---|---|"]
    for s in summary:
        lines.append(f"| {s['title']} | {' … '.join(s['within'])} | {' / '.join(s['outside'])} | "
                     f"{' / '.join(s['failure'])} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small grid (2-3 points per row)")
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated seeds (default 1,2,3)")
    ap.add_argument("--duration", type=float, default=None, metavar="S",
                    help="path time of each flight [s] (default: the whole 150 s path)")
    ap.add_argument("--jobs", type=int, default=1, help="flights at a time (default 1)")
    ap.add_argument("--rows", default=None, help="comma-separated row names (default: every row)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "margins.json")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    rows = grid(args.quick)
    if args.rows:
        wanted = set(args.rows.split(","))
        unknown = wanted - {r.name for r in rows}
        if unknown:
            ap.error(f"unknown rows {sorted(unknown)} (rows: {', '.join(r.name for r in rows)})")
        rows = [r for r in rows if r.name in wanted]
    nominal = Point("nominal")
    points = [nominal] + [p for r in rows for p in r.points]
    tmp = Path(tempfile.mkdtemp(prefix="navig8-margins-"))
    jobs = [(p, s) for p in points for s in seeds]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        done = list(pool.map(lambda i: fly(i, *jobs[i], args.duration, tmp), range(len(jobs))))
    results: dict[Point, list[dict]] = {}
    for (p, s), res in zip(jobs, done, strict=True):
        results.setdefault(p, []).append(res)
        print(f"{p.label:>10} {' '.join(p.plant + p.sim)[:70]:<70} seed {s}: {res['outcome']:<12} "
              + " ".join(f"{k} {res['rmse'][k]:.4f}" for k in AXES), flush=True)
    if _failed(results[nominal]):
        print(f"margins: the nominal flight failed: {_failed(results[nominal])}", file=sys.stderr)
        return 1
    ref = {k: sum(f["rmse"][k] for f in results[nominal]) / len(seeds) for k in AXES}
    summary = [summarise(r, results, ref) for r in rows]
    table = markdown(summary, seeds, args.duration, ref)
    record = {"command": "python bench/margins.py " + " ".join(argv if argv is not None else sys.argv[1:]),
              "seeds": seeds, "duration_s": args.duration, "quick": args.quick, "nominal_rmse_mean": ref,
              "rows": summary,
              "flights": [{"point": p.label, "row": next((r.name for r in rows if p in r.points), "nominal"),
                           "plant": list(p.plant), "sim": list(p.sim), "wind": p.wind, "seed": s,
                           "outcome": res["outcome"], "rmse": res["rmse"],
                           "outcome_detail": res.get("outcome_detail", {}), "error": res.get("error")}
                          for (p, s), res in zip(jobs, done, strict=True)]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2, allow_nan=True) + "\n")
    args.out.with_suffix(".md").write_text(table)
    print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
