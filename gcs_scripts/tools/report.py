"""Turn a flight log into the paper-style figures (PNG) and the RMSE table.

    python -m gcs_scripts.tools.report flight.tlog --out plots/   # desired = the autopilot's targets
    python -m gcs_scripts.tools.report flight.csv --out plots/    # a tools.record / tools.fly CSV
    python -m gcs_scripts.tools.report truth.csv --case paper --path-start 30 --out plots/  # path_start_s

Inputs: a .tlog (replayed through the telemetry recorder: forwarded truth if present, else
the estimate, against POSITION_TARGET_LOCAL_NED / ATTITUDE_TARGET), a FlightRecord CSV, or the
plant's truth CSV (``python -m sitl --truth-log``), which needs the case and the path start
(sim seconds) to know the desired trajectory.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gcs_scripts.analysis import plots, scoring
from gcs_scripts.analysis.logs import load_flight
from gcs_scripts.cli import guarded

__all__ = ["run", "main"]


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

    def go() -> None:
        run(a.log, out_dir=a.out, case=a.case, path_start_s=a.path_start, height_m=a.height,
            source=a.source, duration_s=a.duration)

    return guarded(go, p.prog)


if __name__ == "__main__":
    raise SystemExit(main())
