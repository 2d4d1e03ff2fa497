"""The ``navig8`` commands: ``fly CASE`` over UDP (:func:`fly_udp`) or in one process
(:func:`fly_in_process_cmd`), the report they share (:func:`report`), and ``sim``
(:func:`run_sim`).

``navig8 fly`` starts the pair (:class:`gcs_scripts.flight.launch.SitlPair`) on free ports so it
never collides with a running ground-station setup or another flight; ``navig8 sim`` uses the PX4
SITL defaults (4560, 14550, 14540) so every tool connects unconfigured, every socket on
127.0.0.1 unless ``--bind HOST`` (design.md §6.3).
"""

from __future__ import annotations

import math
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from autopilot.model.airframe import Airframe, ConfigError
from autopilot.navigation.trajectory import make_trajectory
from autopilot.params.store import DEFAULT_VALUES_PATH, ParamError
from gcs_scripts.analysis import scoring
from gcs_scripts.analysis.flight_record import from_inprocess
from gcs_scripts.analysis.outcome import diverged_at, flight_outcome
from gcs_scripts.analysis.plots import write_all
from gcs_scripts.analysis.recording import flight_from_truth_trace
from gcs_scripts.cli import parse_overrides
from gcs_scripts.flight.cases import run_case
from gcs_scripts.flight.inprocess import fly_in_process
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.plan import FlightAborted, FlightPlan
from gcs_scripts.flight.udp_outcome import failsafe_entries, touchdown_from_trace, udp_faults
from sitl.faults import parse_faults
from sitl.ground import GroundParams
from sitl.perturb import PlantSetup, hover_trim_or_explain, plant_setup
from sitl.trim import TrimError
from sitl.truthlog import read_truth_log

__all__ = ["fly_udp", "fly_in_process_cmd", "run_sim", "report", "plant_precheck"]


def plant_precheck(args) -> PlantSetup:
    """The plant's setup from ``--plant``/``--sim`` on the default files, its hover trim solved:
    a bad spec or a plant with no trim fails here, before any process starts (ConfigError, TrimError)."""
    from autopilot.model.airframe import Airframe
    from autopilot.model.sim_config import load_sim_config
    from sitl.plant import Plant

    setup = plant_setup(Airframe.from_yaml(), load_sim_config(), args.plant, args.sim)
    parse_faults(getattr(args, "fault", ()))  # a spec that means nothing fails here (ConfigError)
    if setup.perturbed:
        hover_trim_or_explain(Plant.from_sim(setup.airframe, setup.sim, "none", 0), setup)
    return setup


def _log_dir_args(log_dir: str | None) -> list[str]:
    """The autopilot's ``--log-dir`` for a flight (its parameter copy lives in a temporary directory,
    so the default log directory beside it would vanish with it): absolute, or ``none``."""
    if log_dir is None or str(log_dir).lower() == "none":
        return ["--log-dir", "none"]
    return ["--log-dir", str(Path(log_dir).resolve())]


def fly_udp(args) -> int:
    """``navig8 fly CASE``: the pair, the case's ground-station script over UDP, the report.

    Once the pair is up, the JSON is always written (exit 0): a flight the vehicle left (a
    failsafe, a disarm) or that failed is scored NaN with its ``outcome`` (design.md §7.1)."""
    overrides = parse_overrides(args.set)
    try:
        setup = plant_precheck(args)
    except (ConfigError, TrimError) as exc:
        print(f"navig8: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    try:
        view = _open_view(args)
    except RuntimeError as exc:
        print(f"navig8: {exc}", file=sys.stderr)
        return 2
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
        plant=args.plant,
        sim_overrides=args.sim,
        faults=getattr(args, "fault", ()),
        autopilot_args=_log_dir_args(getattr(args, "log_dir", "none")),
    )
    started = False
    failure: Exception | None = None
    trace = None
    wall0 = time.monotonic()
    try:
        with pair:
            started = True
            try:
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
                    listeners=() if view is None else (_telemetry_feed(view),),
                    follow_down=True,
                )
            except Exception as exc:  # noqa: BLE001 - the flight's failure is its outcome
                failure = exc
        trace = _read_trace(truth)  # the pair has stopped: the plant's log is complete
    except RuntimeError as exc:
        if not started:
            print(f"navig8: {exc}", file=sys.stderr)
            return 1
        failure = failure or exc
    finally:
        shutil.rmtree(truth.parent, ignore_errors=True)
    specs = parse_faults(getattr(args, "fault", ()))
    ground = GroundParams.from_section(setup.sim["ground"])
    gear, gear_xy = ground.gear_height, (ground.gear_x, ground.gear_y)
    if failure is not None:
        rc = _report_failed_udp(args, failure, setup, time.monotonic() - wall0, trace, specs, gear, gear_xy)
        return _close_view(view, rc)
    if res.truth_source != "truth-csv":
        print(
            f"navig8: warning: scored against {res.truth_source}, not the plant's truth log", file=sys.stderr
        )
    fs = failsafe_entries(res.statustext_log)
    failsafes = [f["kind"] for f in fs]
    rec = res.record.window(0.0, None)  # the path, as scored (the record starts at the take-off)
    div = diverged_at(rec.pos_W, rec.euler, rec.pos_d_W)
    detail = {"failsafes": fs}
    if div is not None:
        detail["diverged"] = {"t_s": float(rec.t_s[div[0]]), "reason": div[1]}
    path_start_s = float(res.json["path_start_s"])
    t_end = None if trace is None or not len(trace) else float(trace.time_s[-1])
    td = None if trace is None else touchdown_from_trace(trace, gear, path_start_s, *gear_xy)
    rc = report(
        args,
        res.record,
        "udp",
        res.record.duration_s,
        res.wall_time_s,
        int(res.json.get("saturated_steps", 0)),
        plant=setup.description(),
        outcome=flight_outcome(failsafes, div is not None),
        detail=detail,
        faults=udp_faults(specs, res.statustext_log, fs, t_end, None if td is None else td["t_s"]),
        touchdown=td,
        extra={"path_start_s": path_start_s},
    )
    return _close_view(view, rc)


def _read_trace(path: Path):
    """The plant's truth log, None if it is missing or unreadable (the flight is then scored
    without it, as before)."""
    try:
        return read_truth_log(path) if path.exists() else None
    except (OSError, ValueError):
        return None


def _open_view(args):
    """The viewer ``--view``/``--rrd`` ask for, or None (design.md §7.5); RuntimeError if
    rerun-sdk is missing."""
    if not getattr(args, "view", False) and getattr(args, "rrd", None) is None:
        return None
    from gcs_scripts.view.cli import open_flight_view

    return open_flight_view(args)


def _telemetry_feed(view):
    from gcs_scripts.view.feeds import TelemetryFeed

    return TelemetryFeed(view)


def _close_view(view, rc: int) -> int:
    """Complete the recording; with ``--view``, keep serving until Ctrl-C."""
    if view is None:
        return rc
    view.close()
    if view.rrd_path is not None:
        print(f"recording: {view.rrd_path}")
    if view.url is not None:
        from gcs_scripts.view.cli import wait_for_ctrl_c

        print(f"viewer: {view.url}", flush=True)
        wait_for_ctrl_c()
    return rc


def _report_failed_udp(args, failure: Exception, setup: PlantSetup, wall_s: float, trace=None,
                       specs=(), gear_height: float = 0.0, gear_xy: tuple = (0.0, 0.0)) -> int:
    """The JSON of a UDP flight that did not fly its path to the end, by the in-process rules
    (design.md §7.1): ``failsafe:<kind>`` if the vehicle reported one, ``diverged`` if it left the
    flight otherwise (:class:`FlightAborted`: it disarmed or changed mode) or the truth left the
    path before, else ``exception:<Type>``. A flight that left its path is scored over the path
    flown up to the first failsafe with an action (or to the abort), from the plant's truth log,
    with its ``faults`` and ``touchdown``; one that never started its path gets NaN scores."""
    log = list(getattr(failure, "statustext_log", []))
    if not log:
        log = [(None, t) for t in getattr(failure, "statustexts", [])]
    fs = failsafe_entries(log)
    failsafes = [f["kind"] for f in fs]
    aborted = isinstance(failure, FlightAborted)
    detail: dict = {"failsafes": fs, "error": f"{type(failure).__name__}: {failure}"}
    path_ms = getattr(failure, "path_start_ms", None)
    t_end = None if trace is None or not len(trace) else float(trace.time_s[-1])
    touchdown = None if trace is None else touchdown_from_trace(
        trace, gear_height, None if path_ms is None else path_ms / 1000.0, *gear_xy)
    faults = udp_faults(specs, log, fs, t_end, None if touchdown is None else touchdown["t_s"])
    record = None
    if aborted and path_ms is not None and trace is not None and len(trace):
        acted = [f["t_s"] for f in fs if f["action"] != "none" and f["t_s"] is not None]
        end_ms = acted[0] * 1000.0 if acted else getattr(failure, "abort_ms", None)
        if end_ms is not None and end_ms >= path_ms:
            traj = make_trajectory(args.case, np.array([0.0, 0.0, FlightPlan().hover_height_m]),
                                   duration_s=args.duration)
            record = flight_from_truth_trace(trace, path_start_s=path_ms / 1000.0,
                                             reference_at=traj.reference,
                                             duration_s=(end_ms - path_ms) / 1000.0, case=args.case)
    div = None
    if record is not None and len(record):
        rec = record.window(0.0, None)
        div = diverged_at(rec.pos_W, rec.euler, rec.pos_d_W)
        if div is not None:
            detail["diverged"] = {"t_s": float(rec.t_s[div[0]]), "reason": div[1]}
    if aborted and not failsafes and div is None:
        detail["diverged"] = {"reason": "the vehicle left the flight (disarmed or changed mode)"}
    outcome = flight_outcome(failsafes, aborted or div is not None,
                             None if (aborted or failsafes) else failure)
    print(f"navig8 fly {args.case}: the flight did not complete ({outcome}): "
          f"{' '.join(str(failure).split())}", file=sys.stderr)
    if record is not None and len(record):
        return report(args, record, "udp", record.duration_s, wall_s, 0, plant=setup.description(),
                      outcome=outcome, detail=detail, faults=faults, touchdown=touchdown,
                      extra={"path_start_s": path_ms / 1000.0})
    nan = {k: math.nan for k in scoring.AXES}
    rec = scoring.result_json(case=args.case, transport="udp", feedback=args.feedback, wind=args.wind,
                              seed=args.seed, sim_time_s=math.nan, wall_time_s=wall_s,
                              score=scoring.Score(rmse=dict(nan), max_abs_error=dict(nan), n_samples=0),
                              saturated_steps=0)
    rec.update(plant=setup.description(), outcome=outcome, outcome_detail=detail, faults=faults)
    if touchdown is not None:
        rec["touchdown"] = touchdown
    out = args.json or Path("out") / f"{args.case}-udp.json"
    scoring.write_json(out, rec)
    print(f"result JSON: {out}")
    return 0


def _score(record) -> scoring.Score:
    """The record's score; a record with non-finite samples (a diverged flight) is scored over its
    finite ones, an empty one is NaN."""
    try:
        return scoring.score_flight(record)
    except ValueError:
        pass
    err = scoring.tracking_errors(record.window(0.0, None))
    err = err[np.all(np.isfinite(err), axis=1)]
    if len(err):
        return scoring.score_errors(err)
    nan = {k: math.nan for k in scoring.AXES}
    return scoring.Score(rmse=dict(nan), max_abs_error=dict(nan), n_samples=0)


def blade_pitch_summary(record, overrides: dict) -> dict | None:
    """The flight JSON's ``blade_pitch`` (design.md §3.8, §7.1): the allocation mode asked for
    (``NI_ALLOC_MODE`` of ``--set``, else "default"), each rotor's nominal pitch β0 and the
    pitch β it flew (mean, min, max over the record) [deg]; None without a pitch record."""
    if record.pitch is None or not len(record):
        return None
    af = Airframe.from_yaml()
    b0 = (af.blade_main.theta0, af.blade_tail.theta0, af.blade_main.theta0)
    beta = np.degrees(np.asarray(record.pitch) + np.array(b0))
    out = {"NI_ALLOC_MODE": overrides.get("NI_ALLOC_MODE", "default"),
           "rotors": ["left main", "tail", "right main"],
           "beta0_deg": [float(np.degrees(b)) for b in b0],
           "mean_deg": [float(v) for v in beta.mean(axis=0)],
           "min_deg": [float(v) for v in beta.min(axis=0)],
           "max_deg": [float(v) for v in beta.max(axis=0)]}
    return out


def report(args, record, transport: str, sim_time_s: float, wall_time_s: float, saturated: int,
           plant: dict | None = None, outcome: str = "ok", detail: dict | None = None,
           faults: list | None = None, touchdown: dict | None = None, extra: dict | None = None) -> int:
    """Print the RMSE table of a ``navig8 fly`` flight, write its result JSON (with ``plant`` and
    ``outcome``, design.md §7.1; ``extra``: further keys) and (unless ``--no-plots``) the plots."""
    score = _score(record)
    label = f"{transport}/{args.feedback}"
    print(f"navig8 fly {args.case}: wind={args.wind} feedback={args.feedback} seed={args.seed} "
          f"transport={transport}; {sim_time_s:.1f} s simulated in {wall_time_s:.1f} s "
          f"({sim_time_s / max(wall_time_s, 1e-9):.1f}x real time)")
    if plant:
        print(f"plant-only changes: {plant}")
    print(scoring.format_table(score, label=label))
    print(f"outcome: {outcome}")
    out = args.json or Path("out") / f"{args.case}-{transport}.json"
    rec = scoring.result_json(case=args.case, transport=transport, feedback=args.feedback, wind=args.wind,
                              seed=args.seed, sim_time_s=sim_time_s, wall_time_s=wall_time_s, score=score,
                              saturated_steps=saturated)
    rec.update(plant=dict(plant or {}), outcome=outcome, outcome_detail=dict(detail or {}))
    rec.update(extra or {})
    if touchdown is not None:
        rec["touchdown"] = dict(touchdown)
        print(f"touchdown at {touchdown['t_s']:.2f} s, {touchdown['vz_mps']:.2f} m/s vertical")
    if faults is not None:
        rec["faults"] = list(faults)
        for f in faults:
            seen = "not detected" if f["detected_t_s"] is None else f"detected at {f['detected_t_s']:.2f} s"
            print(f"fault {f['unit']}:{f['instance']}={f['type']}@{f['t_s']}: {seen}, {f['action']}")
    pitch = blade_pitch_summary(record, parse_overrides(getattr(args, "set", None) or []))
    if pitch is not None:
        rec["blade_pitch"] = pitch
    scoring.write_json(out, rec)
    print(f"result JSON: {out}")
    if not args.no_plots and score.n_samples:
        try:
            paths = write_all(record, args.plots)
        except (ValueError, OverflowError) as exc:  # a diverged record may not plot
            print(f"navig8: warning: no plots ({exc})", file=sys.stderr)
        else:
            print(f"plots: {len(paths)} PNGs in {args.plots}/")
    return 0


def fly_in_process_cmd(args) -> int:
    """``navig8 fly CASE --in-process``: plant and flight core in one loop, then the report
    (an exception in the flight is its outcome, design.md §7.1: the JSON is written, exit 0)."""
    try:
        view = _open_view(args)
    except RuntimeError as exc:
        print(f"navig8: {exc}", file=sys.stderr)
        return 2
    observer = None
    if view is not None:
        from gcs_scripts.view.feeds import InProcessFeed

        observer = InProcessFeed(view)
    try:
        res = fly_in_process(args.case, wind=args.wind, feedback=args.feedback, seed=args.seed,
                             duration_s=args.duration, params_path=args.params or DEFAULT_VALUES_PATH,
                             param_overrides=parse_overrides(args.set), plant=args.plant,
                             sim_overrides=args.sim, observer=observer,
                             faults=getattr(args, "fault", ()))
    except (ConfigError, ParamError, TrimError) as exc:
        print(f"navig8: {' '.join(str(exc).split())}", file=sys.stderr)
        return _close_view(view, 2)
    if view is not None:
        view.event(view.last_t_s, f"end of flight: outcome {res.outcome}")
    if res.outcome.startswith("exception:"):
        print(f"navig8: the flight raised {res.outcome_detail.get('error', res.outcome)}", file=sys.stderr)
    record = from_inprocess(res)
    sat = int(res.saturated.sum())
    rc = report(args, record, "in-process", res.sim_time_s, res.wall_time_s, sat, plant=res.plant,
                outcome=res.outcome, detail=res.outcome_detail, faults=res.faults,
                touchdown=res.touchdown)
    return _close_view(view, rc)


def run_sim(args) -> int:
    """``navig8 sim``: the pair on PX4's default ports, paced, until Ctrl-C."""
    try:
        plant_precheck(args)
    except (ConfigError, TrimError) as exc:
        print(f"navig8 sim: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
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
        plant=getattr(args, "plant", ()),
        sim_overrides=getattr(args, "sim", ()),
        faults=getattr(args, "fault", ()),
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
