"""Step a gain over values on a repeated manoeuvre and print the score table.

    python -m gcs_scripts.tools.tune NI_LAT_INDI_P 2 4 9 --case sidestep
    python -m gcs_scripts.tools.tune NI_NN_GAMMA 1 5 20 --case hover --duration 30 --truth-csv truth.csv

For each value: set the parameter (the echo is checked), fly the case as tools.fly does
(arm, take off, offboard to the start, fly, land, auto-disarm) and score it. The original
value is restored at the end, whatever happens (STYLE habit 9). A tqdm bar shows progress.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from autopilot.navigation.trajectory import CASES, make_trajectory
from gcs_scripts.analysis import scoring
from gcs_scripts.cli import add_connection_args, guarded
from gcs_scripts.client.vehicle import connect
from gcs_scripts.flight.cases import fly_and_score
from gcs_scripts.flight.plan import FlightPlan

__all__ = ["TuneRow", "run", "main", "format_tune_table"]


@dataclass(frozen=True)
class TuneRow:
    """One value of the sweep and its score."""

    value: float
    score: scoring.Score
    truth_source: str


def format_tune_table(name: str, rows: list[TuneRow]) -> str:
    """RMSE per axis for each value; the best (lowest sum of RMSE ratios to Table 4) is marked."""
    ref = scoring.PAPER_TABLE4_RMSE
    cost = [sum(r.score.rmse[k] / ref[k] for k in scoring.AXES) for r in rows]
    best = int(np.argmin(cost)) if rows else -1
    head = f"{name:>16} " + " ".join(f"{k:>10}" for k in scoring.AXES) + f" {'sum ratio':>10}"
    lines = [head]
    for i, (r, c) in enumerate(zip(rows, cost)):
        mark = " *" if i == best else ""
        lines.append(
            f"{r.value:>16g} "
            + " ".join(f"{r.score.rmse[k]:>10.4f}" for k in scoring.AXES)
            + f" {c:>10.3f}{mark}"
        )
    return "\n".join(lines)


def run(
    name: str,
    values: list[float],
    *,
    case: str,
    connect_str: str,
    timeout_s: float,
    plan: FlightPlan,
    duration_s: float | None = None,
    truth_csv: str | None = None,
    verbose: bool = False,
    progress=print,
) -> list[TuneRow]:
    """Fly ``case`` once per value of parameter ``name``; restore it; print and return the table.

    ``verbose`` also prints the vehicle's STATUSTEXTs and the waits' progress (off by default,
    for a clean progress bar)."""
    if not values:
        raise ValueError("give at least one value")
    traj = make_trajectory(case, np.array([0.0, 0.0, plan.hover_height_m]), duration_s=duration_s)
    v = connect(connect_str, timeout_s=timeout_s, progress=tqdm.write if verbose else None)
    rows: list[TuneRow] = []
    try:
        original = v.get_param(name, timeout_s=timeout_s)
        try:
            for value in tqdm(values, desc=f"{name} sweep", unit="flight"):
                v.set_param(name, value, timeout_s=timeout_s)
                _, _, source, score = fly_and_score(
                    v, traj, plan, timeout_s=timeout_s, truth_csv=truth_csv, progress=None
                )
                rows.append(TuneRow(value, score, source))
        finally:
            v.set_param(name, original, timeout_s=timeout_s)
    finally:
        v.close()
    progress(f"{case}: RMSE per value of {name} (restored to {original:g}); * = best against paper Table 4")
    progress(format_tune_table(name, rows))
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m gcs_scripts.tools.tune", description=__doc__.splitlines()[0])
    add_connection_args(p, timeout_default=30.0)
    p.add_argument("name", help="parameter to step")
    p.add_argument("values", type=float, nargs="+", help="values to fly")
    p.add_argument(
        "--case", choices=CASES, default="sidestep", help="manoeuvre flown per value (default sidestep)"
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="case duration (case default)")
    p.add_argument("--height", type=float, default=5.0, metavar="M", help="hover height (default 5 m)")
    p.add_argument("--lead", type=float, default=2.0, metavar="S", help="setpoint lead, vehicle seconds")
    p.add_argument("--truth-csv", default=None, metavar="FILE", help="the plant's --truth-log CSV")
    p.add_argument("--verbose", action="store_true", help="print vehicle messages and wait progress")
    a = p.parse_args(argv)
    plan = FlightPlan(hover_height_m=a.height, lead_s=a.lead)

    def go() -> None:
        run(a.name, a.values, case=a.case, connect_str=a.connect, timeout_s=a.timeout, plan=plan,
            duration_s=a.duration, truth_csv=a.truth_csv, verbose=a.verbose)

    return guarded(go, p.prog)


if __name__ == "__main__":
    raise SystemExit(main())
