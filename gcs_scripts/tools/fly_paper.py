"""Fly the paper's trajectory over MAVLink as a ground station would (DESIGN §7; issue 5).

Waits for the vehicle, arms, takes off to the hover height, moves to the path start
(y_d(0) = 4 m beside the hover point), streams time-tagged offboard setpoints (position,
velocity, acceleration, yaw, body pitch) ahead of the vehicle clock for the 150 s path of
paper Eq. 43, lands, and prints the RMSE beside paper Table 4::

    python -m gcs_scripts.tools.fly_paper --connect udpin:0.0.0.0:14540 --truth-csv truth.csv
"""

from __future__ import annotations

from gcs_scripts.flight.cases import case_main, run_case

__all__ = ["run", "main"]

run = run_case


def main(argv: list[str] | None = None) -> int:
    return case_main("paper", argv, __doc__.splitlines()[0], "python -m gcs_scripts.tools.fly_paper")


if __name__ == "__main__":
    raise SystemExit(main())
