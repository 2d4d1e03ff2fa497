"""Command-line plumbing shared by every ground-station script (STYLE habits 10, 11).

Every script takes a pymavlink connection string (``--connect``, PX4 SITL's API port by
default) and ``--timeout`` (how long to wait for the vehicle to answer), and exits non-zero
with a one-line message when no vehicle answers or a step fails: 1 for a failed flight or
exchange, 2 for bad usage (argparse's own code).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from gcs_scripts.client.vehicle import (
    DEFAULT_CONNECT,
    CommandFailed,
    MissionError,
    NoVehicle,
    ParamRejected,
    WaitTimeout,
)
from gcs_scripts.flight.plan import FlightAborted

__all__ = ["add_connection_args", "guarded", "parse_overrides", "EXIT_FAILED", "EXIT_USAGE"]

EXIT_FAILED = 1
EXIT_USAGE = 2


def add_connection_args(parser: argparse.ArgumentParser, timeout_default: float = 10.0) -> None:
    """Add ``--connect`` and ``--timeout``."""
    parser.add_argument(
        "--connect",
        default=DEFAULT_CONNECT,
        metavar="CONN",
        help=f"pymavlink connection string: udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT "
        f"(default {DEFAULT_CONNECT}, where PX4-style autopilots send API telemetry)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=timeout_default,
        metavar="S",
        help=f"seconds to wait for the vehicle and for each step (default {timeout_default:g})",
    )


def guarded(fn: Callable[[], int | None], name: str) -> int:
    """Run ``fn``; turn the expected failures into a message on stderr and exit code 1."""
    try:
        code = fn()
    except NoVehicle as err:
        print(f"{name}: no vehicle: {err}", file=sys.stderr)
        return EXIT_FAILED
    except (
        WaitTimeout,
        CommandFailed,
        ParamRejected,
        MissionError,
        FlightAborted,
        ValueError,
        OSError,
    ) as err:
        print(f"{name}: {type(err).__name__}: {err}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    return 0 if code is None else int(code)


def parse_overrides(items: list[str], prog: str = "navig8") -> dict[str, float]:
    """``--set NAME=VALUE`` items as {NAME: value}; a malformed item exits with a one-line message."""
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"{prog}: --set expects NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise SystemExit(f"{prog}: --set {name}: not a number: {value!r}") from None
    return out
