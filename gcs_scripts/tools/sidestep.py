"""Sidestep (ADS-33-style): a minimum-jerk lateral step of --distance metres, then hold (issue 5).

python -m gcs_scripts.tools.sidestep --connect udpin:0.0.0.0:14540 --distance 2
"""

from __future__ import annotations

from gcs_scripts.flight.cases import case_main, run_case

__all__ = ["run", "main"]

run = run_case


def _extra(p) -> None:
    p.add_argument(
        "--distance",
        dest="distance_m",
        type=float,
        default=2.0,
        metavar="M",
        help="step distance along W +y (west) [m] (default 2)",
    )


def main(argv: list[str] | None = None) -> int:
    return case_main(
        "sidestep", argv, __doc__.splitlines()[0], "python -m gcs_scripts.tools.sidestep", extra=_extra
    )


if __name__ == "__main__":
    raise SystemExit(main())
