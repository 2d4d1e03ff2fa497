"""Record a flight's telemetry: a .tlog (readable by pymavlink's mavlogdump.py) and a CSV.

    python -m gcs_scripts.tools.record --tlog flight.tlog --csv flight.csv --until-disarmed
    python -m gcs_scripts.tools.record --tlog flight.tlog --duration 60    # vehicle seconds

The tlog holds every message received, each prefixed with its 8-byte big-endian µs time
stamp (the standard tlog layout). The CSV is a :class:`FlightRecord` (see
:func:`gcs_scripts.analysis.flight_record.write_csv`) of the forwarded ground truth
(HIL_STATE_QUATERNION) if the autopilot sends it, else the autopilot's estimate, against its
own target telemetry (POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET).
"""

from __future__ import annotations

import argparse

from gcs_scripts.analysis.flight_record import write_csv
from gcs_scripts.analysis.recording import TelemetryRecorder, flight_from_telemetry
from gcs_scripts.analysis.tlog import TlogWriter
from gcs_scripts.cli import add_connection_args, guarded
from gcs_scripts.client.streams import request_streams
from gcs_scripts.client.vehicle import Vehicle, connect

__all__ = ["run", "main"]


def _record_until(v: Vehicle, duration_s: float | None, until_disarmed: bool, timeout_s: float) -> None:
    state = {"was_armed": v.armed, "t_end": None if duration_s is None else v.clock.now() + duration_s}

    def getter():
        v.pump()
        state["was_armed"] |= v.armed
        return v.clock.now()

    def done(now: float) -> bool:
        if state["t_end"] is not None and now >= state["t_end"]:
            return True
        return until_disarmed and state["was_armed"] and not v.armed

    budget = (duration_s if duration_s is not None else 24 * 3600.0) + timeout_s
    v.wait(getter, done, timeout_s=budget, description="the end of the recording")


def run(
    *,
    connect_str: str,
    timeout_s: float,
    tlog: str | None,
    csv: str | None,
    duration_s: float | None,
    until_disarmed: bool,
    progress=print,
) -> int:
    """Record until ``duration_s`` vehicle seconds passed and/or the vehicle disarmed after arming."""
    if duration_s is None and not until_disarmed:
        raise ValueError("give --duration and/or --until-disarmed")
    v = connect(connect_str, timeout_s=timeout_s, progress=None)
    rec = TelemetryRecorder()
    v.listeners.append(rec)
    writer = None
    try:
        writer = TlogWriter(tlog) if tlog else None
        if writer is not None:
            v.listeners.append(writer)
        request_streams(v, truth=True, note=progress)
        try:
            _record_until(v, duration_s, until_disarmed, timeout_s)
        except KeyboardInterrupt:
            progress("stopped by the user")
    finally:
        if writer is not None:
            writer.close()
        v.close()
    if tlog:
        progress(f"wrote {tlog}")
    if csv:
        source = "truth" if rec.truth else "estimate"
        record = flight_from_telemetry(rec, source)
        progress(f"wrote {write_csv(record, csv)} ({len(record)} {source} samples)")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m gcs_scripts.tools.record", description=__doc__.splitlines()[0]
    )
    add_connection_args(p)
    p.add_argument("--tlog", default=None, metavar="FILE", help="write the telemetry log here")
    p.add_argument("--csv", default=None, metavar="FILE", help="write the flight record CSV here")
    p.add_argument(
        "--duration", type=float, default=None, metavar="S", help="record this many vehicle seconds"
    )
    p.add_argument("--until-disarmed", action="store_true", help="stop when the vehicle disarms after arming")
    a = p.parse_args(argv)
    if not a.tlog and not a.csv:
        p.error("give --tlog and/or --csv")

    def go() -> int:
        return run(connect_str=a.connect, timeout_s=a.timeout, tlog=a.tlog, csv=a.csv, duration_s=a.duration,
                   until_disarmed=a.until_disarmed)

    return guarded(go, p.prog)


if __name__ == "__main__":
    raise SystemExit(main())
