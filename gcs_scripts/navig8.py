"""``navig8``: the project's one command: fly a case, run the sim.

    navig8 fly CASE [--in-process] [--wind none|paper|paper-physical|dryden|gust] [--feedback ekf|truth]
                    [--seed N] [--json PATH] [--plots DIR | --no-plots] [--duration S]
                    [--plant NAME=VALUE|NAME=xFACTOR ...] [--sim SECTION.KEY=VALUE ...]
                    [--fault UNIT[:INSTANCE]=TYPE@T ...]
    navig8 sim [--speed FACTOR] [--wind ...] [--seed N] [--plant ...] [--sim ...] [--fault ...]
    navig8 logs list | download [ID|last] [--out DIR] | plot FILE.ulg   (gcs_scripts.tools.logs)
    navig8 fly CASE ... --view [--view-port P] | --rrd FILE        the 3-D viewer (gcs_scripts.view)
    navig8 view FILE.rrd | FILE.ulg | udp:HOST:PORT [--port P]

``--plant`` and ``--sim`` change the plant only (design.md §3.7), ``--fault`` fails a part of
it (design.md §3.9); the result JSON records them (``plant``, ``faults``) and the flight's
``outcome`` (``ok``, ``failsafe:<kind>``, ``diverged``, ``exception:<Type>``; design.md §7.1).

``fly`` without ``--in-process`` is the real thing: it starts the plant and the autopilot as
two processes, flies CASE with the matching ground-station script over MAVLink/UDP in
lockstep at ``--speed max``, prints the RMSE table beside paper Table 4, writes the result
JSON (``"transport": "udp"``) and the plots, and stops both processes. ``--in-process``
steps the same plant and flight core in one Python loop, with no sockets
(:mod:`gcs_scripts.flight.inprocess`). ``sim`` starts the pair paced for a ground station and keeps
it running until Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autopilot.navigation.trajectory import CASES
from gcs_scripts.campaign import cli as campaign_cli
from gcs_scripts.flight import session
from gcs_scripts.tools import logs as logs_tool
from gcs_scripts.tuning import cli as tune_cli
from gcs_scripts.view import cli as view_cli
from sitl.wind import WIND_MODELS

__all__ = ["main"]


def argv_after(argv: list[str] | None, word: str) -> list[str]:
    """The arguments after the sub-command ``word`` (re-parsed by that tool)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    return argv[argv.index(word) + 1:]


def _add_plant_args(p: argparse.ArgumentParser) -> None:
    """``--plant`` and ``--sim``: plant-only perturbations (design.md §3.7)."""
    p.add_argument("--plant", action="append", default=[], metavar="NAME=VALUE|NAME=xFACTOR",
                   help="change the plant's airframe only, never the autopilot's model (repeatable): an "
                        "airframe field (mass, motor_tau, C_T_main, Ixx, ...) or a group (C_T, inertia), "
                        "e.g. mass=x1.2, motor_tau=0.06")
    p.add_argument("--sim", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="change a plant setting of params/sim.yaml (repeatable), "
                        "e.g. sensors.fix_latency=0.04")
    p.add_argument("--fault", action="append", default=[], metavar="UNIT[:INSTANCE]=TYPE@T",
                   help="inject a failure into the plant at simulated time T [s] (repeatable; design.md "
                        "§3.9): units motor (1 left, 2 tail, 3 right), servo (1, 3), blade, gyro, accel, "
                        "mag, baro, vio, gps; types off, stuck, garbage, intermittent, e.g. motor:2=stuck@60")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="navig8", description="Navig8 SITL: fly cases, run the sim.")
    sub = ap.add_subparsers(dest="command", required=True)
    fly = sub.add_parser("fly", help="fly a case and score it against paper Table 4")
    fly.add_argument("case", choices=CASES)
    fly.add_argument("--in-process", action="store_true",
                     help="plant and autopilot core in one Python loop, no sockets (tests, tuning)")
    fly.add_argument("--wind", choices=WIND_MODELS, default="none", help="wind model (default none)")
    fly.add_argument("--feedback", choices=("ekf", "truth"), default="ekf",
                     help="outer-loop feedback: ekf (default) or truth (the paper's noiseless setting)")
    fly.add_argument("--seed", type=int, default=1, help="seed of the sensors and wind (default 1)")
    fly.add_argument("--duration", type=float, default=None, metavar="S",
                     help="path time to fly [s] (default: the case's duration, 150 s for paper)")
    fly.add_argument("--json", type=Path, default=None, metavar="PATH",
                     help="result JSON (default out/CASE-TRANSPORT.json)")
    fly.add_argument("--plots", type=Path, default=Path("out/plots"), metavar="DIR",
                     help="directory for the paper-style PNGs (default out/plots)")
    fly.add_argument("--no-plots", action="store_true", help="do not write plots")
    fly.add_argument("--params", type=Path, default=None, metavar="FILE",
                     help="autopilot parameter values YAML (default params/autopilot.yaml; never modified)")
    fly.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                     help="set a parameter for this flight (repeatable)")
    fly.add_argument("--speed", default="max",
                     help="UDP flight pacing: max (unpaced) or a real-time factor (default max)")
    fly.add_argument("--timeout", type=float, default=600.0, metavar="S",
                     help="UDP flight: wall-clock limit for the whole flight [s]")
    fly.add_argument("--log-dir", default="out/logs", metavar="DIR|none",
                     help="UDP flight: where the autopilot writes the flight's ULog (default out/logs; "
                          "none: no log)")
    _add_plant_args(fly)
    view_cli.add_fly_args(fly)
    sim = sub.add_parser("sim", help="start plant + autopilot for a ground station; Ctrl-C stops")
    sim.add_argument("--speed", default="1", help="real-time factor or max (unpaced) (default 1)")
    sim.add_argument("--wind", choices=WIND_MODELS, default="none")
    sim.add_argument("--seed", type=int, default=1)
    sim.add_argument("--instance", type=int, default=0, metavar="N",
                     help="PX4-style instance: every port + N, system id N + 1 (default 0)")
    sim.add_argument("--bind", default=None, metavar="HOST",
                     help="address both processes bind (default 127.0.0.1: this machine only; e.g. "
                          "0.0.0.0 exposes every port to the network, with a warning)")
    sim.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                     help="MAVLink 2 signing on the GCS and API links, the key (64 hex digits or a "
                          "passphrase) read from FILE's first line")
    sim.add_argument("--params", type=Path, default=None, metavar="FILE",
                     help="autopilot parameter values YAML it loads and persists to")
    _add_plant_args(sim)
    logs = sub.add_parser("logs", help="flight logs over MAVLink: list, download, plot")
    logs_tool.add_subcommands(logs)
    tune_cli.add_parser(sub)
    campaign_cli.add_parser(sub, tune_cli.add_backend_args)
    view_cli.add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "logs":
        return logs_tool.main(argv_after(argv, "logs"))
    if args.command == "fly":
        return session.fly_in_process_cmd(args) if args.in_process else session.fly_udp(args)
    if args.command == "tune":
        return tune_cli.run(args)
    if args.command == "campaign":
        return campaign_cli.run(args)
    if args.command == "view":
        return view_cli.run(args)
    return session.run_sim(args)


if __name__ == "__main__":
    sys.exit(main())
