"""Fly a reference case over MAVLink and score it: what every case of
``python -m gcs_scripts.tools.fly`` and ``navig8 fly`` over UDP share (design.md §7).

:func:`run_case` connects, flies the case with :func:`gcs_scripts.flight.plan.fly_case`, builds a
:class:`FlightRecord` from the best truth available (the plant's truth CSV, else forwarded
HIL_STATE_QUATERNION, else, with a warning, the autopilot's estimate), prints the RMSE table
beside paper Table 4, and optionally writes the result JSON and the paper-style plots.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.navigation.trajectory import make_trajectory
from gcs_scripts.analysis import plots, scoring
from gcs_scripts.analysis.flight_record import FlightRecord, write_csv
from gcs_scripts.analysis.outcome import failsafe_kind
from gcs_scripts.analysis.recording import TelemetryRecorder, flight_from_telemetry, flight_from_truth_trace
from gcs_scripts.analysis.tlog import TlogWriter
from gcs_scripts.client.streams import request_streams
from gcs_scripts.client.vehicle import Vehicle, connect
from gcs_scripts.flight.plan import FlightAborted, FlightPlan, FlightTimes, fly_case, follow_to_ground
from sitl.truthlog import read_truth_log

__all__ = [
    "CaseResult",
    "run_case",
    "fly_and_score",
    "score_source",
]

#: The autopilot's control (lockstep) rate [Hz], to scale sampled saturation to steps.
CONTROL_RATE_HZ = 100.0


@dataclass(frozen=True)
class CaseResult:
    """A flown case: phase times, the record scored, its score and where the truth came from."""

    case: str
    times: FlightTimes
    record: FlightRecord
    score: scoring.Score
    truth_source: str  # "truth-csv", "hil-state" or "estimate"
    sim_time_s: float
    wall_time_s: float
    json: dict
    #: every STATUSTEXT with the vehicle time it arrived at [ms] (Vehicle.statustext_log)
    statustext_log: tuple = ()


def score_source(
    rec: TelemetryRecorder, times: FlightTimes, trajectory, truth_csv: str | Path | None, case: str
) -> tuple[FlightRecord, str]:
    """The FlightRecord of the path from the best truth available, and its source name."""
    start_s, end_s = times.path_start_ms / 1000.0, times.path_end_ms / 1000.0
    duration = trajectory.duration_s
    if truth_csv is not None and Path(truth_csv).exists():
        trace = read_truth_log(truth_csv)
        if len(trace) and trace.time_s[-1] >= end_s - 0.05:
            return flight_from_truth_trace(
                trace, path_start_s=start_s, reference_at=trajectory.reference, duration_s=duration, case=case
            ), "truth-csv"
    if rec.truth and rec.truth[-1][0] >= end_s - 0.5:
        return flight_from_telemetry(
            rec,
            "truth",
            path_start_s=start_s,
            reference_at=trajectory.reference,
            duration_s=duration,
            case=case,
        ), "hil-state"
    return flight_from_telemetry(
        rec,
        "estimate",
        path_start_s=start_s,
        reference_at=trajectory.reference,
        duration_s=duration,
        case=case,
    ), "estimate"


def fly_and_score(
    v: Vehicle,
    trajectory,
    plan: FlightPlan,
    *,
    timeout_s: float,
    truth_csv: str | None = None,
    progress=print,
    rec: TelemetryRecorder | None = None,
) -> tuple[FlightTimes, FlightRecord, str, scoring.Score]:
    """On an open vehicle: fly ``trajectory`` (:func:`fly_case`) and score it against the best truth.

    Returns the phase times, the record, its truth source and the score; prints the table.
    ``rec`` (optional) is the recorder to fill, for callers that want the raw telemetry too.
    """
    rec = TelemetryRecorder() if rec is None else rec
    v.listeners.append(rec)
    try:
        # a truth CSV is exact: no need for the stream
        request_streams(v, truth=truth_csv is None, note=v.progress)
        times = fly_case(v, trajectory, plan, timeout_s=timeout_s)
    finally:
        v.listeners.remove(rec)
    record, source = score_source(rec, times, trajectory, truth_csv, trajectory.name)
    score = scoring.score_flight(record)
    if progress is not None:
        if source == "estimate":
            progress("WARNING: no ground truth received; scored against the autopilot's own estimate")
        progress(
            f"{trajectory.name}: path from vehicle time {times.path_start_ms / 1000:.3f} s, "
            f"scored against {source}"
        )
        progress(scoring.format_table(score))
    return times, record, source, score


def run_case(
    case: str,
    *,
    connect_str: str,
    timeout_s: float,
    plan: FlightPlan,
    truth_csv: str | None = None,
    json_path: str | None = None,
    plots_dir: str | None = None,
    csv_path: str | None = None,
    tlog_path: str | None = None,
    feedback: str = "unknown",
    wind: str = "unknown",
    seed: int = 0,
    distance_m: float = 2.0,
    theta_target_rad: float = 0.8,
    duration_s: float | None = None,
    progress=print,
    listeners=(),
    follow_down: bool = False,
) -> CaseResult:
    """Connect to ``connect_str``, fly ``case`` as :func:`fly_case` does, score it, print the table.

    ``feedback``, ``wind`` and ``seed`` describe how the processes were started; they go into
    the JSON only. ``distance_m``/``theta_target_rad``/``duration_s`` shape the case
    (:func:`autopilot.navigation.trajectory.make_trajectory`). ``csv_path`` writes the FlightRecord CSV,
    ``tlog_path`` a telemetry log of the flight. ``listeners`` are further
    :attr:`Vehicle.listeners` for the flight (the viewer's telemetry feed, design.md §7.5).
    ``follow_down``: when the vehicle leaves the flight (:class:`FlightAborted`, a failsafe),
    watch it to the ground (:func:`follow_to_ground`) before the exception goes on, so the
    plant's truth log has the touchdown (design.md §7.1). The exception carries
    ``statustexts`` and ``statustext_log`` (each with its vehicle time).
    """
    wall0 = time.monotonic()
    traj = make_trajectory(
        case,
        np.array([0.0, 0.0, plan.hover_height_m]),
        duration_s=duration_s,
        distance_m=distance_m,
        theta_target_rad=theta_target_rad,
    )
    v = connect(connect_str, timeout_s=timeout_s, progress=progress)
    tlog = None
    if tlog_path:
        tlog = TlogWriter(tlog_path)
        v.listeners.append(tlog)
    v.listeners.extend(listeners)
    try:
        vt0 = v.clock.now()
        rec = TelemetryRecorder()
        try:
            times, record, source, score = fly_and_score(
                v, traj, plan, timeout_s=timeout_s, truth_csv=truth_csv, progress=progress, rec=rec
            )
        except Exception as exc:
            if isinstance(exc, FlightAborted) and follow_down:
                follow_to_ground(v)  # the commander lands it (or it falls): the touchdown
            exc.statustexts = list(v.statustexts)  # the caller's outcome (design.md §7.1)
            exc.statustext_log = list(v.statustext_log)
            raise
        sim_s, wall_s = v.clock.now() - vt0, time.monotonic() - wall0
        failsafes = [k for k in (failsafe_kind(t) for t in v.statustexts) if k is not None]
        texts = tuple(v.statustext_log)
    finally:
        if tlog is not None:
            tlog.close()
        v.close()
    sat = int(np.sum(record.saturated)) if record.saturated is not None else 0
    sat_fraction = rec.saturated_fraction(times.path_start_ms / 1000.0, times.path_end_ms / 1000.0)
    if record.saturated is None and sat_fraction is not None:
        # the autopilot samples its saturation flag (NAMED_VALUE_FLOAT "sat") slower than it
        # steps: scale the sampled fraction to the path's control steps (an estimate)
        sat = int(round(sat_fraction * traj.duration_s * CONTROL_RATE_HZ))
    result = scoring.result_json(
        case=case,
        transport="udp",
        feedback=feedback,
        wind=wind,
        seed=seed,
        sim_time_s=sim_s,
        wall_time_s=wall_s,
        score=score,
        saturated_steps=sat,
    )
    result["truth_source"] = source
    result["saturated_fraction"] = sat_fraction
    # where the path lies on the vehicle (= simulation) clock, for tools.report on the truth CSV
    result["path_start_s"] = times.path_start_ms / 1000.0
    result["path_end_s"] = times.path_end_ms / 1000.0
    result["late_setpoints"] = times.late_setpoints  # 0: the flight did not depend on the speed
    result["failsafes"] = failsafes  # condition names of the vehicle's "Failsafe: ..." STATUSTEXTs
    if json_path:
        scoring.write_json(json_path, result)
    if csv_path:
        write_csv(record, csv_path)
    if plots_dir:
        for p in plots.write_all(record, plots_dir):
            if progress is not None:
                progress(f"wrote {p}")
    return CaseResult(
        case=case,
        times=times,
        record=record,
        score=score,
        truth_source=source,
        sim_time_s=sim_s,
        wall_time_s=wall_s,
        json=result,
        statustext_log=texts,
    )
