"""``navig8 view`` and the ``--view``/``--rrd`` options of ``navig8 fly`` (design.md §7.5).

    navig8 fly CASE [--in-process] --view [--view-port P]   live, in the browser, while it flies
    navig8 fly CASE [--in-process] --rrd FILE               the same as a recording file
    navig8 view FILE.rrd | FILE.ulg [--port P]              replay a recording or a flight log
    navig8 view udp:HOST:PORT [--port P] [--rrd FILE]       a running ``navig8 sim``, live

Every server binds 127.0.0.1; the printed URL opens the web viewer shipped in rerun-sdk (no
internet needed; ``pip install -e '.[view]'``). The servers stay up until Ctrl-C.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["add_fly_args", "open_flight_view", "wait_for_ctrl_c", "desired_points", "add_parser", "run"]


def add_fly_args(p: argparse.ArgumentParser) -> None:
    """``--view``, ``--view-port``, ``--rrd`` of ``navig8 fly``."""
    p.add_argument("--view", action="store_true",
                   help="serve the live 3-D viewer on 127.0.0.1 and stream the flight (prints its URL; "
                        "the viewer stays up after the flight until Ctrl-C)")
    p.add_argument("--view-port", type=int, default=None, metavar="P",
                   help="TCP port of the web viewer (default a free one)")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE",
                   help="write the flight as a Rerun recording (navig8 view FILE replays it)")


def desired_points(case: str, duration_s: float | None = None, hover_height_m: float = 5.0,
                   step_s: float = 0.2) -> np.ndarray:
    """(N, 3) points of a case's desired path in W [m], every ``step_s`` of path time."""
    from autopilot.navigation.trajectory import make_trajectory

    traj = make_trajectory(case, np.array([0.0, 0.0, hover_height_m]), duration_s=duration_s)
    ts = np.arange(0.0, traj.duration_s + 1e-9, step_s)
    return np.array([traj.reference(float(t)).pos_W for t in ts])


def open_flight_view(args, note=print):
    """The :class:`FlightView` ``args`` ask for (``--view``, ``--rrd``), or None; with the case's
    desired path drawn. Raises :class:`gcs_scripts.view.stream.ViewerUnavailable` without rerun-sdk."""
    if not getattr(args, "view", False) and getattr(args, "rrd", None) is None:
        return None
    from gcs_scripts.view.stream import FlightView

    view = FlightView(serve=bool(args.view), rrd_path=args.rrd, web_port=args.view_port, note=note)
    view.desired_path(desired_points(args.case, args.duration))
    return view


def wait_for_ctrl_c(note=print) -> None:
    """Block until SIGINT or SIGTERM (the servers live as long as this process)."""
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    old = signal.signal(signal.SIGINT, _stop), signal.signal(signal.SIGTERM, _stop)
    note("viewer: serving until Ctrl-C")
    try:
        while not stop["flag"]:
            time.sleep(0.2)
    finally:
        signal.signal(signal.SIGINT, old[0])
        signal.signal(signal.SIGTERM, old[1])


def add_parser(sub) -> None:
    """The ``view`` sub-command."""
    p = sub.add_parser("view", help="the 3-D viewer in the browser: a recording, a flight log or a live sim")
    p.add_argument("source", metavar="FILE.rrd|FILE.ulg|udp:HOST:PORT",
                   help="a recording (navig8 fly --rrd), a flight log (.ulg), or udp:HOST:PORT of a running "
                        "navig8 sim's ground-station port (18570 + instance) to attach to as a peer; any "
                        "other pymavlink connection string (udpin:0.0.0.0:14550) is used as it is")
    p.add_argument("--port", type=int, default=None, metavar="P", help="TCP port of the web viewer")
    p.add_argument("--rrd", type=Path, default=None, metavar="FILE",
                   help="udp: also record what is shown to this file")
    p.add_argument("--timeout", type=float, default=20.0, metavar="S",
                   help="udp: wall seconds to wait for the vehicle's first heartbeat (default 20)")


def run(args) -> int:
    """``navig8 view SOURCE``: serve it, print the URL, stay up until Ctrl-C."""
    from gcs_scripts.view.stream import ViewerUnavailable

    src = str(args.source)
    try:
        if src.endswith(".rrd"):
            from gcs_scripts.view.stream import serve_recording_file

            serve_recording_file(Path(src), web_port=args.port)
        elif src.endswith(".ulg"):
            from gcs_scripts.view.feeds import replay_ulog
            from gcs_scripts.view.stream import FlightView

            if not Path(src).is_file():
                raise FileNotFoundError(f"no such flight log: {src}")
            view = FlightView(serve=True, web_port=args.port)
            t0, t1 = replay_ulog(Path(src), view)
            view.close()
            print(f"viewer: {src}: {t1 - t0:.1f} s of flight")
        else:
            return _live(src, args)
    except (ViewerUnavailable, FileNotFoundError, ValueError, OSError) as exc:
        print(f"navig8 view: {exc}", file=sys.stderr)
        return 2
    wait_for_ctrl_c()
    return 0


def _live(src: str, args) -> int:
    """Attach to a vehicle over MAVLink and show it until Ctrl-C."""
    from pymavlink import mavutil

    from gcs_scripts.view.feeds import TelemetryFeed
    from gcs_scripts.view.stream import FlightView

    conn_str = "udpout:" + src[len("udp:"):] if src.startswith("udp:") else src
    conn = mavutil.mavlink_connection(conn_str, source_system=255, source_component=191, dialect="common")
    mav = mavutil.mavlink
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    view = feed = None
    deadline = time.monotonic() + args.timeout
    last_hb = -1e9
    try:
        while not stop["flag"]:
            now = time.monotonic()
            if now - last_hb >= 1.0:  # a ground-station peer: the vehicle streams to us
                last_hb = now
                conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            msg = conn.recv_match(blocking=True, timeout=0.2)
            if msg is None or msg.get_type() == "BAD_DATA":
                if feed is None and time.monotonic() > deadline:
                    print(f"navig8 view: no vehicle heartbeat on {src} within {args.timeout:g} s",
                          file=sys.stderr)
                    return 1
                continue
            if feed is None:
                if msg.get_type() != "HEARTBEAT" or msg.autopilot == mav.MAV_AUTOPILOT_INVALID:
                    continue
                view = FlightView(serve=True, web_port=args.port, rrd_path=args.rrd)
                feed = TelemetryFeed(view)
                print(f"viewer: attached to system {msg.get_srcSystem()} on {src} (Ctrl-C stops)", flush=True)
            feed(msg)
    finally:
        if view is not None:
            view.close()
        conn.close()
    return 0
