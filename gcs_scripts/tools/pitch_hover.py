"""Pitch hover: hold position while the body pitch ramps to --theta and holds (issue 5).

The paper's convention: positive θ lowers the nose. The target is capped by the trajectory
to the feasible envelope (tilt limit less a margin).

    python -m gcs_scripts.tools.pitch_hover --connect udpin:0.0.0.0:14540 --theta 0.8
"""

from __future__ import annotations

from gcs_scripts.flight.cases import case_main, run_case

__all__ = ["run", "main"]

run = run_case


def _extra(p) -> None:
    p.add_argument(
        "--theta",
        dest="theta_target_rad",
        type=float,
        default=0.8,
        metavar="RAD",
        help="pitch target, paper convention (positive lowers the nose) [rad] (default 0.8)",
    )


def main(argv: list[str] | None = None) -> int:
    return case_main(
        "pitch-hover", argv, __doc__.splitlines()[0], "python -m gcs_scripts.tools.pitch_hover", extra=_extra
    )


if __name__ == "__main__":
    raise SystemExit(main())
