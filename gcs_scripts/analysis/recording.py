"""Building a FlightRecord from what a ground station can see (design.md §6.2, §7).

Sources of the *actual* state, best first:

* the plant's ground-truth CSV (``python -m sitl --truth-log FILE``, read by
  :func:`sitl.truthlog.read_truth_log`): full precision, wind and actuators included;
* HIL_STATE_QUATERNION, when the autopilot forwards the plant's ground truth: attitude exact,
  position from lat/lon (1e-7 deg ≈ 1 cm steps) and alt (mm) about HOME_POSITION;
* the autopilot's estimate (LOCAL_POSITION_NED + ATTITUDE): what the vehicle believes, not truth.

The *desired* state comes from the trajectory evaluated at path time
``t - path_start`` (exact), or, for a log with no trajectory, from the autopilot's own
POSITION_TARGET_LOCAL_NED / ATTITUDE_TARGET telemetry.

Vehicle time: the autopilot's ``time_boot_ms`` counts the simulation clock (the HIL_SENSOR
``time_usec`` of the plant), so sim time [s] = time_boot_ms / 1000.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from autopilot.model import frames
from autopilot.model.datatypes import Reference
from autopilot.model.geo import Home
from gcs_scripts.analysis.flight_record import FlightRecord

__all__ = [
    "TelemetryRecorder",
    "desired_along",
    "flight_from_truth_trace",
    "flight_from_samples",
    "flight_from_telemetry",
]


def desired_along(
    t_path_s: np.ndarray, reference_at: Callable[[float], Reference]
) -> tuple[np.ndarray, np.ndarray]:
    """(pos_d_W (N, 3), euler_d (N, 3)) of a reference at each path time; phi_d is NaN."""
    pos = np.zeros((len(t_path_s), 3))
    eul = np.full((len(t_path_s), 3), np.nan)
    for i, t in enumerate(t_path_s):
        r = reference_at(float(t))
        pos[i] = r.pos_W
        eul[i, 1], eul[i, 2] = r.theta, r.psi
    return pos, eul


def _unique_increasing(t: np.ndarray) -> np.ndarray:
    """Indices of the samples after the last reset (time going back), repeats dropped."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    back = np.flatnonzero(np.diff(t) < 0)
    start = int(back[-1]) + 1 if len(back) else 0
    keep = np.concatenate([[True], np.diff(t[start:]) > 0])
    return start + np.flatnonzero(keep)


def flight_from_samples(
    t_sim_s,
    pos_W,
    euler,
    *,
    path_start_s: float,
    reference_at,
    duration_s: float | None,
    case: str = "",
    **optional,
) -> FlightRecord:
    """FlightRecord from actual samples at sim times, desired from ``reference_at``.

    Samples before the path start are kept with the desired pose of path time 0 (so plots
    show the approach); scoring windows from path time 0 by default. ``optional`` are
    FlightRecord's optional arrays (vel_W, actuators, wind_vel_W, wind_force_B, ...),
    aligned with ``t_sim_s``; unknown names raise TypeError from FlightRecord.
    """
    t = np.asarray(t_sim_s, dtype=float)
    idx = _unique_increasing(t)
    t_path = t[idx] - path_start_s
    if duration_s is not None:
        keep = t_path <= duration_s + 1e-9
        idx, t_path = idx[keep], t_path[keep]
    pos_d, eul_d = desired_along(np.maximum(t_path, 0.0), reference_at)
    extra = {k: (None if v is None else np.asarray(v)[idx]) for k, v in optional.items()}
    return FlightRecord(
        t_s=t_path,
        pos_W=np.asarray(pos_W)[idx],
        euler=np.asarray(euler)[idx],
        pos_d_W=pos_d,
        euler_d=eul_d,
        case=case,
        **extra,
    )


def flight_from_truth_trace(
    trace, *, path_start_s: float, reference_at, duration_s: float | None, case: str = ""
) -> FlightRecord:
    """FlightRecord from a :class:`sitl.truthlog.TruthTrace` (ground truth with wind and actuators)."""
    return flight_from_samples(
        trace.time_s,
        trace.pos_W,
        trace.euler,
        path_start_s=path_start_s,
        reference_at=reference_at,
        duration_s=duration_s,
        case=case,
        vel_W=trace.vel_W,
        actuators=trace.actuators,
        wind_vel_W=trace.wind_W,
        wind_force_B=trace.wind_force_B,
        pitch=getattr(trace, "pitch", None),
    )


@dataclass
class TelemetryRecorder:
    """A :attr:`Vehicle.listeners` callback (or a log-replay sink) collecting state samples.

    ``truth`` rows: (sim time [s], x, y, z W, phi, theta, psi) from HIL_STATE_QUATERNION;
    ``estimate`` rows: the same from LOCAL_POSITION_NED and the latest ATTITUDE;
    ``target`` rows: (time [s], x, y, z W, yaw psi [rad]) from POSITION_TARGET_LOCAL_NED;
    ``pitch_target`` rows: (time [s], theta_d) from ATTITUDE_TARGET;
    ``saturation`` rows: (time [s], 0/1) from the autopilot's NAMED_VALUE_FLOAT "sat";
    ``commands`` rows: (time [s], w1, tail, w3, a1, a3) from ACTUATOR_OUTPUT_STATUS (normalised,
    the HIL_ACTUATOR_CONTROLS order).
    """

    def saturated_fraction(self, t_from_s: float, t_to_s: float) -> float | None:
        """Fraction of the "sat" samples in [t_from_s, t_to_s] that report saturation (None: none)."""
        vals = [v for t, v in self.saturation if t_from_s <= t <= t_to_s]
        return None if not vals else float(np.mean(np.asarray(vals) > 0.5))

    home: Home | None = None
    truth: list[tuple[float, ...]] = field(default_factory=list)
    estimate: list[tuple[float, ...]] = field(default_factory=list)
    target: list[tuple[float, ...]] = field(default_factory=list)
    pitch_target: list[tuple[float, ...]] = field(default_factory=list)
    saturation: list[tuple[float, float]] = field(default_factory=list)
    commands: list[tuple[float, ...]] = field(default_factory=list)
    _att: tuple[float, float, float] | None = None

    def __call__(self, msg) -> None:
        kind = msg.get_type()
        if kind == "HOME_POSITION" and self.home is None:
            self.home = Home(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)
        elif kind == "HIL_STATE_QUATERNION" and self.home is not None:
            n, e, d = self.home.to_local(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
            eul = frames.euler_from_quat(
                frames.quat_w_from_ned(np.asarray(msg.attitude_quaternion, dtype=float))
            )
            self.truth.append((msg.time_usec * 1e-6, n, -e, -d, *eul))
        elif kind == "ATTITUDE":
            self._att = frames.euler_w_from_ned(msg.roll, msg.pitch, msg.yaw)
        elif kind == "LOCAL_POSITION_NED" and self._att is not None:
            self.estimate.append((msg.time_boot_ms * 1e-3, msg.x, -msg.y, -msg.z, *self._att))
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self.target.append((msg.time_boot_ms * 1e-3, msg.x, -msg.y, -msg.z, -msg.yaw))
        elif kind == "ACTUATOR_OUTPUT_STATUS" and msg.active >= 5:
            self.commands.append((msg.time_usec * 1e-6, *[float(v) for v in msg.actuator[:5]]))
        elif kind == "NAMED_VALUE_FLOAT" and msg.name == "sat":
            self.saturation.append((msg.time_boot_ms * 1e-3, float(msg.value)))
        elif kind == "ATTITUDE_TARGET":
            q = frames.quat_w_from_ned(np.asarray(msg.q, dtype=float))
            self.pitch_target.append((msg.time_boot_ms * 1e-3, frames.euler_from_quat(q)[1]))

    def rows(self, source: str) -> np.ndarray:
        """(N, 7) array of ``truth`` or ``estimate`` rows."""
        data = {"truth": self.truth, "estimate": self.estimate}[source]
        return np.asarray(data, dtype=float).reshape(-1, 7)


def flight_from_telemetry(
    rec: TelemetryRecorder,
    source: str,
    *,
    path_start_s: float | None = None,
    reference_at=None,
    duration_s: float | None = None,
    case: str = "",
) -> FlightRecord:
    """FlightRecord from recorded telemetry (``source`` "truth" or "estimate").

    With ``reference_at`` (and ``path_start_s``) the desired state is the trajectory's; without,
    it is the autopilot's target telemetry sample-and-held onto the state times, and path time
    0 is the first sample (or ``path_start_s``).
    """
    rows = rec.rows(source)
    if len(rows) == 0:
        raise ValueError(f"no {source} samples recorded")
    if reference_at is not None:
        if path_start_s is None:
            raise ValueError("path_start_s is needed with reference_at")
        return flight_from_samples(
            rows[:, 0],
            rows[:, 1:4],
            rows[:, 4:7],
            path_start_s=path_start_s,
            reference_at=reference_at,
            duration_s=duration_s,
            case=case,
        )
    tgt = np.asarray(rec.target, dtype=float).reshape(-1, 5)
    if len(tgt) == 0:
        raise ValueError("no trajectory given and no POSITION_TARGET_LOCAL_NED recorded")
    idx = _unique_increasing(rows[:, 0])
    rows = rows[idx]
    j = np.clip(np.searchsorted(tgt[:, 0], rows[:, 0], side="right") - 1, 0, len(tgt) - 1)
    eul_d = np.column_stack([np.full(len(rows), np.nan), np.zeros(len(rows)), tgt[j, 4]])
    pit = np.asarray(rec.pitch_target, dtype=float).reshape(-1, 2)
    if len(pit):
        jp = np.clip(np.searchsorted(pit[:, 0], rows[:, 0], side="right") - 1, 0, len(pit) - 1)
        eul_d[:, 1] = pit[jp, 1]
    t0 = rows[0, 0] if path_start_s is None else path_start_s
    return FlightRecord(
        t_s=rows[:, 0] - t0,
        pos_W=rows[:, 1:4],
        euler=rows[:, 4:7],
        pos_d_W=tgt[j, 1:4],
        euler_d=eul_d,
        case=case,
        commands=_held(rec.commands, rows[:, 0], 6),
    )


def _held(samples: list[tuple[float, ...]], t: np.ndarray, width: int) -> np.ndarray | None:
    """Sample-and-hold ``samples`` (time first) onto times ``t``; None when there are none."""
    data = np.asarray(samples, dtype=float).reshape(-1, width)
    if len(data) == 0:
        return None
    j = np.clip(np.searchsorted(data[:, 0], t, side="right") - 1, 0, len(data) - 1)
    return data[j, 1:]
