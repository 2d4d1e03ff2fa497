"""Fly a reference case over MAVLink as a ground station would, and score it (design.md §7).

    python -m gcs_scripts.tools.fly paper --connect udpin:0.0.0.0:14540 --truth-csv truth.csv
    python -m gcs_scripts.tools.fly hover --duration 60
    python -m gcs_scripts.tools.fly sidestep --distance 2
    python -m gcs_scripts.tools.fly climb-descent --distance 2
    python -m gcs_scripts.tools.fly pitch-hover --theta 0.8

Every case is the same flight card (:func:`gcs_scripts.flight.cases.run_case`): wait for the
vehicle, arm, take off to the hover height, move to the path start, stream time-tagged offboard
setpoints (position, velocity, acceleration, yaw, body pitch) ahead of the vehicle clock, land,
and print the RMSE beside paper Table 4. The cases differ only in their row of :data:`CASE_SCRIPTS`:
a summary and the options that shape the trajectory.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from gcs_scripts.cli import add_connection_args, guarded
from gcs_scripts.flight.cases import run_case
from gcs_scripts.flight.plan import FlightPlan

__all__ = ["CaseOption", "CaseScript", "CASE_SCRIPTS", "parser", "main"]

PROG = "python -m gcs_scripts.tools.fly"


@dataclass(frozen=True)
class CaseOption:
    """A command-line option of a case, passed to :func:`run_case` as keyword ``dest``."""

    flag: str
    dest: str
    default: float
    metavar: str
    help: str


@dataclass(frozen=True)
class CaseScript:
    """One case: its trajectory name (:func:`autopilot.navigation.trajectory.make_trajectory`), a summary
    and its options."""

    name: str
    summary: str
    options: tuple[CaseOption, ...] = ()


_DISTANCE = "--distance", "distance_m", 2.0, "M"

#: The cases, one row each.
CASE_SCRIPTS: tuple[CaseScript, ...] = (
    CaseScript("paper", "the paper's trajectory: from y_d(0) = 4 m beside the hover point, the 150 s "
               "path of paper Eq. 43"),
    CaseScript("hover", "hover (ADS-33-style): hold the hover point for the case duration"),
    CaseScript("sidestep", "sidestep (ADS-33-style): a minimum-jerk lateral step of --distance metres, "
               "then hold",
               (CaseOption(*_DISTANCE, "step distance along W +y (west) [m] (default 2)"),)),
    CaseScript("pitch-hover", "pitch hover: hold position while the body pitch ramps to --theta and holds "
               "(paper convention: positive lowers the nose; capped to the tilt envelope less a margin)",
               (CaseOption("--theta", "theta_target_rad", 0.8, "RAD", "pitch target, paper convention "
                           "(positive lowers the nose) [rad] (default 0.8)"),)),
    CaseScript("climb-descent", "climb and descent (ADS-33-style): a minimum-jerk climb of --distance "
               "metres, hold, descend back",
               (CaseOption(*_DISTANCE, "climb height [m] (default 2)"),)),
)


def _add_flight_args(p: argparse.ArgumentParser, hover_height_m: float = 5.0) -> None:
    """The options every case shares."""
    add_connection_args(p, timeout_default=30.0)
    p.add_argument(
        "--height",
        type=float,
        default=hover_height_m,
        metavar="M",
        help=f"hover height above home, the case's origin (default {hover_height_m:g} m)",
    )
    p.add_argument(
        "--lead",
        type=float,
        default=2.0,
        metavar="S",
        help="send setpoints this far ahead of the vehicle clock (vehicle seconds, default 2)",
    )
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="setpoint rate (default 100 Hz)")
    p.add_argument("--settle", type=float, default=5.0, metavar="S", help="hold at the start before the path")
    p.add_argument("--no-land", action="store_true", help="stay airborne at the end")
    p.add_argument("--no-pitch", action="store_true", help="do not send the body pitch setpoint")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="path duration (case default)")
    p.add_argument(
        "--truth-csv",
        default=None,
        metavar="FILE",
        help="the plant's --truth-log CSV to score against (else forwarded HIL_STATE_QUATERNION)",
    )
    p.add_argument("--json", default=None, metavar="PATH", help="write the result JSON here")
    p.add_argument("--plots", default=None, metavar="DIR", help="write the paper-style PNGs here")
    p.add_argument("--csv", default=None, metavar="PATH", help="write the flight record CSV here")
    p.add_argument("--tlog", default=None, metavar="PATH", help="write the flight's telemetry log here")
    p.add_argument("--feedback", default="unknown", help="label for the JSON: how the autopilot was started")
    p.add_argument("--wind", default="unknown", help="label for the JSON: the plant's wind model")
    p.add_argument("--seed", type=int, default=0, help="label for the JSON: the plant's seed")


def parser() -> argparse.ArgumentParser:
    """One sub-command per row of :data:`CASE_SCRIPTS`, each with the shared options and its own."""
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="case", required=True, metavar="CASE")
    for case in CASE_SCRIPTS:
        c = sub.add_parser(case.name, help=case.summary, description=case.summary)
        _add_flight_args(c)
        for o in case.options:
            c.add_argument(o.flag, dest=o.dest, type=float, default=o.default, metavar=o.metavar, help=o.help)
    return p


def main(argv: list[str] | None = None) -> int:
    a = parser().parse_args(argv)
    case = next(c for c in CASE_SCRIPTS if c.name == a.case)
    plan = FlightPlan(
        hover_height_m=a.height,
        lead_s=a.lead,
        rate_hz=a.rate,
        settle_s=a.settle,
        send_pitch=not a.no_pitch,
        land=not a.no_land,
    )
    shape = {o.dest: getattr(a, o.dest) for o in case.options}

    labels = {"feedback": a.feedback, "wind": a.wind, "seed": a.seed}  # for the JSON only
    outputs = {"json_path": a.json, "plots_dir": a.plots, "csv_path": a.csv, "tlog_path": a.tlog}

    def go() -> None:
        run_case(case.name, connect_str=a.connect, timeout_s=a.timeout, plan=plan, truth_csv=a.truth_csv,
                 duration_s=a.duration, **outputs, **labels, **shape)

    return guarded(go, f"{PROG} {case.name}")


if __name__ == "__main__":
    raise SystemExit(main())
