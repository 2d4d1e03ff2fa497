"""The ``navig8`` commands: ``fly CASE`` over UDP (:func:`fly_udp`) or in one process
(:func:`fly_in_process_cmd`), the report they share (:func:`report`), and ``sim``
(:func:`run_sim`).

``navig8 fly`` starts the pair (:class:`gcs_scripts.flight.launch.SitlPair`) on free ports so it
never collides with a running ground-station setup or another flight; ``navig8 sim`` uses the PX4
SITL defaults (4560, 14550, 14540) so every tool connects unconfigured, every socket on
127.0.0.1 unless ``--bind HOST`` (design.md §6.3).
"""

from __future__ import annotations

import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

from autopilot.model.airframe import ConfigError
from autopilot.params.store import DEFAULT_VALUES_PATH, ParamError
from gcs_scripts.analysis import scoring
from gcs_scripts.analysis.flight_record import from_inprocess
from gcs_scripts.analysis.plots import write_all
from gcs_scripts.cli import parse_overrides
from gcs_scripts.flight.cases import run_case
from gcs_scripts.flight.inprocess import fly_in_process
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.plan import FlightPlan

__all__ = ["fly_udp", "fly_in_process_cmd", "run_sim", "report"]


def fly_udp(args) -> int:
    """``navig8 fly CASE``: the pair, the case's ground-station script over UDP, the report."""
    overrides = parse_overrides(args.set)
    out_dir = Path("out")
    out_dir.mkdir(exist_ok=True)
    truth = Path(tempfile.mkdtemp(prefix="navig8-truth-")) / "truth.csv"
    pair = SitlPair(
        wind=args.wind,
        seed=args.seed,
        speed=args.speed,
        feedback=args.feedback,
        params_values=overrides,
        params_file=args.params,
        truth_log=truth,
    )
    try:
        with pair:
            res = run_case(
                args.case,
                connect_str=pair.api_connect,
                timeout_s=args.timeout,
                plan=FlightPlan(),
                truth_csv=str(truth),
                feedback=args.feedback,
                wind=args.wind,
                seed=args.seed,
                duration_s=args.duration,
                progress=None,
            )
    except RuntimeError as exc:
        print(f"navig8: {exc}", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(truth.parent, ignore_errors=True)
    if res.truth_source != "truth-csv":
        print(
            f"navig8: warning: scored against {res.truth_source}, not the plant's truth log", file=sys.stderr
        )
    return report(
        args,
        res.record,
        "udp",
        res.record.duration_s,
        res.wall_time_s,
        int(res.json.get("saturated_steps", 0)),
    )


def report(args, record, transport: str, sim_time_s: float, wall_time_s: float, saturated: int) -> int:
    """Print the RMSE table of a ``navig8 fly`` flight, write its result JSON and (unless
    ``--no-plots``) the plots."""
    score = scoring.score_flight(record)
    label = f"{transport}/{args.feedback}"
    print(f"navig8 fly {args.case}: wind={args.wind} feedback={args.feedback} seed={args.seed} "
          f"transport={transport}; {sim_time_s:.1f} s simulated in {wall_time_s:.1f} s "
          f"({sim_time_s / max(wall_time_s, 1e-9):.1f}x real time)")
    print(scoring.format_table(score, label=label))
    out = args.json or Path("out") / f"{args.case}-{transport}.json"
    rec = scoring.result_json(case=args.case, transport=transport, feedback=args.feedback, wind=args.wind,
                              seed=args.seed, sim_time_s=sim_time_s, wall_time_s=wall_time_s, score=score,
                              saturated_steps=saturated)
    scoring.write_json(out, rec)
    print(f"result JSON: {out}")
    if not args.no_plots:
        paths = write_all(record, args.plots)
        print(f"plots: {len(paths)} PNGs in {args.plots}/")
    return 0


def fly_in_process_cmd(args) -> int:
    """``navig8 fly CASE --in-process``: plant and flight core in one loop, then the report."""
    try:
        res = fly_in_process(args.case, wind=args.wind, feedback=args.feedback, seed=args.seed,
                             duration_s=args.duration, params_path=args.params or DEFAULT_VALUES_PATH,
                             param_overrides=parse_overrides(args.set))
    except (ConfigError, ParamError) as exc:
        print(f"navig8: {exc}", file=sys.stderr)
        return 2
    record = from_inprocess(res)
    sat = int(res.saturated.sum())
    return report(args, record, "in-process", res.sim_time_s, res.wall_time_s, sat)


def run_sim(args) -> int:
    """``navig8 sim``: the pair on PX4's default ports, paced, until Ctrl-C."""
    pair = SitlPair(
        wind=args.wind,
        seed=args.seed,
        speed=args.speed,
        params_values=None,
        params_file=args.params,
        ports="px4",
        echo=True,
        instance=args.instance,
        bind=getattr(args, "bind", None),
        signing_key_file=getattr(args, "signing_key", None),
    )
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    try:
        pair.start()
        print(
            "navig8 sim: running (Ctrl-C stops). Connect:\n"
            f"  QGroundControl: automatic on UDP {pair.gcs_port}\n"
            f"  MAVProxy:       mavproxy.py --master=udpin:0.0.0.0:{pair.gcs_port}\n"
            f"  MAVSDK:         System().connect(system_address='udpin://0.0.0.0:{pair.api_port}')\n"
            f"  pymavlink:      mavutil.mavlink_connection('udpin:0.0.0.0:{pair.api_port}')",
            flush=True,
        )
        while not stop["flag"] and pair.alive():
            time.sleep(0.2)
    except RuntimeError as exc:
        print(f"navig8 sim: {exc}", file=sys.stderr)
        return 1
    finally:
        pair.stop()
    print("navig8 sim: stopped", flush=True)
    return 0
