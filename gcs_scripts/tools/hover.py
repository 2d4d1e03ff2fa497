"""Hover (ADS-33-style): hold the hover point for the case duration and score it (issue 5).

python -m gcs_scripts.tools.hover --connect udpin:0.0.0.0:14540 --duration 60
"""

from __future__ import annotations

from gcs_scripts.flight.cases import case_main, run_case

__all__ = ["run", "main"]

run = run_case


def main(argv: list[str] | None = None) -> int:
    return case_main("hover", argv, __doc__.splitlines()[0], "python -m gcs_scripts.tools.hover")


if __name__ == "__main__":
    raise SystemExit(main())
