"""A UDP flight's failsafes, ``faults`` and ``touchdown`` from what the ground station saw
(design.md §7.1): the vehicle's STATUSTEXT (with the vehicle time each arrived at), the failures
it asked the plant for (``--fault``) and the plant's truth log.

The same rules as in process (:func:`gcs_scripts.flight.inprocess.fault_records`): each injected
failure that started, matched to the autopilot's report of it (``Motor 2 failure: stuck, ...``,
``Mag #0 fail: TIMEOUT!``: :func:`autopilot.fault_log.fault_from_text`), with the action the
autopilot took (a lost fix or IMU: the failsafe's); a report that matches no injection is a
false alarm (``t_s`` None). Times are on the plant's clock (= vehicle time), the clock ``--fault``
times are given on over UDP; ``detected_t_s`` is the vehicle time the report arrived at (to the
telemetry's resolution, a step or two). The touchdown is the first truth sample at or below the
feet's height (``ground.gear_height``) after the path started (after the first sample above 1 m
if the path never started), ``vz_mps`` the true vertical speed of the sample before it.

Pure: values in, dicts out.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.fault_log import DetectedFault, fault_from_text
from gcs_scripts.analysis.outcome import failsafe_kind
from gcs_scripts.flight.failsafe_landing import foot_reach
from gcs_scripts.flight.inprocess import fault_records

__all__ = ["failsafe_entries", "udp_faults", "touchdown_from_trace", "TERMINATE_TEXT", "ROTOR_TERMINATE_TEXT"]

#: The commander's flight termination on an unusable estimate (autopilot.commander.vehicle): it
#: follows the estimator failsafe's own text and is that failsafe's action (design.md §5.2).
TERMINATE_TEXT = "Failsafe: estimate unusable - terminate"
#: The same for a dead rotor (COM_ACT_TERM): it follows the actuator failsafe's text (§5.4).
ROTOR_TERMINATE_TEXT = "Failsafe: rotor lost - terminate"
#: which failsafe each termination text escalates
_ESCALATES = {TERMINATE_TEXT: "estimator_failure", ROTOR_TERMINATE_TEXT: "actuator_failure"}


def failsafe_entries(statustext_log) -> list[dict]:
    """The failsafes the vehicle reported, ``[{kind, t_s, action}]`` in order (``t_s`` the vehicle
    time the text arrived at [s], None if unknown), as the in-process flight lists them."""
    out: list[dict] = []
    for t_ms, text in statustext_log:
        text = str(text).strip()
        if text in _ESCALATES:
            for fs in reversed(out):
                if fs["kind"] == _ESCALATES[text]:
                    fs["action"] = "terminate"
                    break
            continue
        kind = failsafe_kind(text)
        if kind is not None:
            out.append({"kind": kind, "t_s": None if t_ms is None else t_ms / 1000.0,
                        "action": text.rsplit(" - ", 1)[1]})
    return out


def udp_faults(injected, statustext_log, failsafes: list[dict], t_end_s: float | None,
               touchdown_s: float | None = None) -> list[dict]:
    """The flight JSON's ``faults`` (module docstring): ``injected`` the :class:`sitl.faults.FaultSpec`
    asked for (those that started by ``t_end_s``, the flight's last vehicle time [s], count; None:
    all), ``statustext_log`` ``[(time_boot_ms, text)]``, ``failsafes`` from :func:`failsafe_entries`.
    Detections after ``touchdown_s`` (the failsafe's touchdown, [s]) are left out, as the
    in-process flight ends there: an estimator that has hit the ground is no flight's fault."""
    detected: list[DetectedFault] = []
    for t_ms, text in statustext_log:
        f = fault_from_text(text)
        if f is not None and t_ms is not None and (touchdown_s is None or t_ms / 1000.0 <= touchdown_s):
            unit, inst, kind, action = f
            if not any(d.unit == unit and d.instance == inst for d in detected):
                detected.append(DetectedFault(unit, inst, kind, int(t_ms) * 1000, action, str(text)))
    started = [s for s in injected if t_end_s is None or s.t_s <= t_end_s]
    out = fault_records(started, detected, 0, failsafes)
    for f in out:  # whole milliseconds of vehicle time, as they arrived
        if f["detected_t_s"] is not None:
            f["detected_t_s"] = round(f["detected_t_s"], 3)
    return out


def touchdown_from_trace(trace, gear_height: float, after_s: float | None, gear_x: float = 0.0,
                         gear_y: float = 0.0) -> dict | None:
    """The first foot contact in ``trace`` (:class:`sitl.truthlog.TruthTrace`) at or after
    ``after_s`` [s, plant clock] (None: after the first sample above 1 m), ``{t_s, vz_mps,
    position, tilt_deg}``, as in process (design.md §7.1): the first sample whose lowest foot
    (±gear_x, ±gear_y, −gear_height in B; :func:`failsafe_landing.foot_reach`) is at the ground,
    the vertical speed of the sample before it, the tilt of body z there (a trace without
    attitude: level); None if the vehicle never came down."""
    t = np.asarray(trace.time_s, dtype=float)
    z = np.asarray(trace.pos_W, dtype=float)[:, 2] if len(t) else np.zeros(0)
    if not len(t):
        return None
    q = getattr(trace, "q_WB", None)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1)) if q is None else np.asarray(q, dtype=float)
    if after_s is None:
        up = np.flatnonzero(z > 1.0)
        if not len(up):
            return None
        start = int(up[0])
    else:
        start = int(np.searchsorted(t, after_s))
    i = next((k for k in range(start, len(t))
              if z[k] <= foot_reach(q[k], gear_height, gear_x, gear_y)), None)  # NaN: never
    if i is None:
        return None
    j = max(i - 1, 0)  # the last sample in the air: within one step the stiff contact slows it
    r22 = 1.0 - 2.0 * (q[i, 1] ** 2 + q[i, 2] ** 2)
    return {"t_s": float(t[i]), "vz_mps": float(trace.vel_W[j, 2]),
            "position": [float(v) for v in trace.pos_W[i]],
            "tilt_deg": math.degrees(math.acos(max(-1.0, min(1.0, float(r22)))))}
