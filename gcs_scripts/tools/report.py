"""Turn a flight log into the paper-style figures (PNG) and the RMSE table (issue 5).

    python -m gcs_scripts.tools.report flight.tlog --out plots/   # desired = the autopilot's targets
    python -m gcs_scripts.tools.report flight.csv --out plots/    # a record.py / fly_*.py CSV
    python -m gcs_scripts.tools.report truth.csv --case paper --path-start 30 --out plots/  # path_start_s

Inputs: a .tlog (replayed through the telemetry recorder: forwarded truth if present, else
the estimate, against POSITION_TARGET_LOCAL_NED / ATTITUDE_TARGET), a FlightRecord CSV, or the
plant's truth CSV (``python -m sitl --truth-log``), which needs the case and the path start
(sim seconds) to know the desired trajectory.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from autopilot.trajectory import make_trajectory
from gcs_scripts.analysis import plots, scoring
from gcs_scripts.analysis.flight_record import FlightRecord, read_csv
from gcs_scripts.analysis.recording import TelemetryRecorder, flight_from_telemetry, flight_from_truth_trace
from gcs_scripts.cli import guarded
from sitl.truthlog import read_truth_log

__all__ = ["run", "main", "load_flight"]


def _from_tlog(path: Path, source: str | None) -> FlightRecord:
    conn = mavutil.mavlink_connection(str(path), dialect="common")
    rec = TelemetryRecorder()
    try:
        while (msg := conn.recv_match(blocking=False)) is not None:
            if msg.get_type() != "BAD_DATA":
                rec(msg)
    finally:
        conn.close()
    return flight_from_telemetry(rec, source or ("truth" if rec.truth else "estimate"))


def load_flight(
    path: str | Path,
    *,
    case: str | None = None,
    path_start_s: float | None = None,
    height_m: float = 5.0,
    source: str | None = None,
    duration_s: float | None = None,
) -> FlightRecord:
    """Read a .tlog, a FlightRecord CSV or a plant truth CSV into a FlightRecord."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{p}: no such file")
    if p.suffix.lower() == ".tlog":
        return _from_tlog(p, source)
    header = p.open().readline()
    if header.startswith("t_s,"):
        return read_csv(p, case=case or "")
    if header.startswith("time_s,"):
        if case is None or path_start_s is None:
            raise ValueError("a truth CSV needs --case and --path-start to know the desired trajectory")
        traj = make_trajectory(case, np.array([0.0, 0.0, height_m]), duration_s=duration_s)
        return flight_from_truth_trace(
            read_truth_log(p),
            path_start_s=path_start_s,
            reference_at=traj.reference,
            duration_s=traj.duration_s,
            case=case,
        )
    raise ValueError(f"{p}: neither a .tlog, a flight record CSV nor a truth CSV")


def run(
    log: str,
    *,
    out_dir: str,
    case: str | None = None,
    path_start_s: float | None = None,
    height_m: float = 5.0,
    source: str | None = None,
    duration_s: float | None = None,
    progress=print,
) -> list[Path]:
    """Write the figures of ``log`` into ``out_dir`` and print its RMSE table; return the PNG paths.

    For a truth CSV, ``case``, ``path_start_s`` (the case JSON's ``path_start_s``) and, if the
    flight was shortened, ``duration_s`` say which trajectory was flown and when.
    """
    flight = load_flight(
        log, case=case, path_start_s=path_start_s, height_m=height_m, source=source, duration_s=duration_s
    )
    if len(flight) == 0:
        raise ValueError(f"{log}: no samples")
    progress(scoring.format_table(scoring.score_flight(flight, t_from_s=0.0 if flight.t_s[-1] > 0 else None)))
    paths = plots.write_all(flight, out_dir)
    for p in paths:
        progress(f"wrote {p}")
    return paths


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m gcs_scripts.tools.report", description=__doc__.splitlines()[0]
    )
    p.add_argument("log", help=".tlog, flight record CSV, or plant truth CSV")
    p.add_argument("--out", default="out", metavar="DIR", help="directory for the PNGs (default out/)")
    p.add_argument("--case", default=None, help="trajectory case (for a truth CSV)")
    p.add_argument(
        "--path-start", type=float, default=None, metavar="S", help="path start, sim seconds (truth CSV)"
    )
    p.add_argument(
        "--height", type=float, default=5.0, metavar="M", help="hover height of the case (default 5)"
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="path duration (truth CSV)")
    p.add_argument("--source", choices=("truth", "estimate"), default=None, help="tlog: which state to plot")
    a = p.parse_args(argv)
    return guarded(
        lambda: (
            run(
                a.log,
                out_dir=a.out,
                case=a.case,
                path_start_s=a.path_start,
                height_m=a.height,
                source=a.source,
                duration_s=a.duration,
            ),
            0,
        )[1],
        p.prog,
    )


if __name__ == "__main__":
    raise SystemExit(main())
