"""Read a flight log into a :class:`FlightRecord`: a .tlog, a FlightRecord CSV, or the plant's
truth CSV (``python -m sitl --truth-log``).

A .tlog is replayed through the telemetry recorder (forwarded truth if present, else the estimate,
against POSITION_TARGET_LOCAL_NED / ATTITUDE_TARGET); a truth CSV needs the case and the path start
(sim seconds) to know the desired trajectory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pymavlink import mavutil

from autopilot.navigation.trajectory import make_trajectory
from gcs_scripts.analysis.flight_record import FlightRecord, read_csv
from gcs_scripts.analysis.recording import TelemetryRecorder, flight_from_telemetry, flight_from_truth_trace
from sitl.truthlog import read_truth_log

__all__ = ["load_flight"]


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
