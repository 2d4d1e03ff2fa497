"""The failures the flight software has detected, each reported once (design.md §5.3).

:class:`FaultLog` collects what the estimator and the controller found out (a magnetometer or
barometer failed by its consistency test, the position fix or the IMU gone) into one list of
:class:`DetectedFault`, each once, with the time it was detected, the action taken and the
STATUSTEXT in PX4's words (its sensor validator: ``"Mag #0 fail: TIMEOUT!"``; ``ERR DNST``, the
error density, for a sensor that reads nonsense). The shell sends the text (MAV_SEVERITY_CRITICAL),
the flight log records it, SYS_STATUS clears the sensor's health bit (:meth:`FaultLog.healthy`),
and the flight JSON lists it (``faults``): in process from this log, over UDP from the
STATUSTEXT read back (:func:`fault_from_text`, design.md §7.1).

Pure: inputs in, the new faults out; no clock, no I/O.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["DetectedFault", "FaultLog", "ACTIONS", "CAUSE_ACTIONS", "REANCHOR_ACTION", "actuator_action",
           "fault_from_text"]

#: What the vehicle does about a detected failure.
ACTIONS = {
    "mag": "isolated: no longer fused, heading from the fix and the accelerations",
    "baro": "isolated: no longer fused",
    "vio": "estimator failsafe (COM_EKF_ACT)",
    "gyro": "estimator failsafe (COM_EKF_ACT, terminate when the estimate is unusable)",
    "accel": "estimator failsafe (COM_EKF_ACT, terminate when the estimate is unusable)",
}
#: what the vehicle does about a sensor failure of one kind, where it differs from :data:`ACTIONS`:
#: an IMU bias step is re-learnt, not starved (design.md §5.3.1)
CAUSE_ACTIONS = {
    ("gyro", "wrong"): "bias re-learnt: its covariance reopened, the aiding sensors not blamed",
    ("accel", "wrong"): "bias re-learnt: its covariance reopened, the aiding sensors not blamed",
}
#: what the vehicle does about a failed actuator (design.md §5.4), by unit and kind
ACTUATOR_ACTIONS = {("motor", "stuck"): "flown on its blade pitch (the speed as measured)",
                    ("blade", "stuck"): "flown on its rotor speed (the pitch as measured)",
                    ("servo", "stuck"): "tilt held, its speed allocated, x by the pitch attitude; "
                                        "actuator failsafe (COM_ACT_FAIL_ACT)",
                    ("servo", "slow"): "flown on, its identified lag taken out of its command"}
#: what the vehicle does about a fix whose frame jumped (design.md §5.3)
REANCHOR_ACTION = "re-anchored: the fix's jump taken as a frame offset"
_REANCHOR_RE = re.compile(r"^Vision position reset: [0-9.]+ m$")
_PX4_NAME = {"mag": "Mag", "baro": "Baro", "vio": "Vision", "gyro": "Gyro", "accel": "Accel"}
_PX4_CAUSE = {"off": "TIMEOUT", "garbage": "ERR DNST", "stuck": "STALE", "slow": "TIMEOUT",
              "wrong": "HIGH BIAS"}
_ACT_NAME = {"motor": "Motor", "servo": "Servo", "blade": "Blade pitch"}
#: an actuator failure's words in its STATUSTEXT, by kind (any other: "no response")
_ACT_WHAT = {"stuck": "stuck", "wrong": "wrong output", "slow": "slow response"}
_SENSOR_RE = re.compile(r"^(\w+) #0 fail: (.+)!$")
_ACTUATOR_RE = re.compile(r"^(Motor|Servo|Blade pitch) (\d+) failure: "
                          r"(stuck|no response|wrong output|slow response), ")


def actuator_action(unit: str, kind: str) -> str:
    """What the vehicle does about a failed actuator (:data:`ACTUATOR_ACTIONS`, design.md §5.4):
    a dead rotor is beyond the airframe; a wrong one is flown as a stuck one, its fitted error
    taken out of its command."""
    if (unit, kind) == ("motor", "off"):
        return "beyond the airframe: flight termination (COM_ACT_TERM)"
    held = "allocated around: held at its measured state"
    action = ACTUATOR_ACTIONS.get((unit, kind), ACTUATOR_ACTIONS.get((unit, "stuck"), held))
    if kind == "wrong":
        action += "; its fitted error taken out of its command"
    return action


def fault_from_text(text: str) -> tuple[str, int, str, str] | None:
    """The ``(unit, instance, type, action)`` of a failure's STATUSTEXT as :class:`FaultLog`
    words it (a ground station's view of the detection, design.md §7.1), else None. A sensor's
    TIMEOUT reads as ``off`` (a slow part says the same words); a re-anchored fix's ``Vision
    position reset`` as ``wrong``."""
    text = str(text).strip()
    if _REANCHOR_RE.match(text):
        return "vio", 1, "wrong", REANCHOR_ACTION
    m = _SENSOR_RE.match(text)
    if m is not None:
        unit = next((u for u, n in _PX4_NAME.items() if n == m.group(1)), None)
        if unit is None:
            return None
        cause = next((c for c, n in _PX4_CAUSE.items() if n == m.group(2)), m.group(2).lower())
        return unit, 1, cause, CAUSE_ACTIONS.get((unit, cause), ACTIONS[unit])
    m = _ACTUATOR_RE.match(text)
    if m is not None:
        unit = next(u for u, n in _ACT_NAME.items() if n == m.group(1))
        kind = next((k for k, w in _ACT_WHAT.items() if w == m.group(3)), "off")
        return unit, int(m.group(2)), kind, actuator_action(unit, kind)
    return None


@dataclass(frozen=True, slots=True)
class DetectedFault:
    """One detected failure: ``unit`` (MAVLink FAILURE_UNIT name), ``instance`` (1-based),
    ``type`` (what it looked like: ``off`` or ``garbage``), ``detected_us`` [µs, sensor clock],
    ``action`` (:data:`ACTIONS`) and ``text`` (the STATUSTEXT)."""

    unit: str
    instance: int
    type: str
    detected_us: int
    action: str
    text: str


class FaultLog:
    """The detected failures of one vehicle, in the order they were found (module docstring)."""

    def __init__(self):
        self.faults: list[DetectedFault] = []
        self._units: set[str] = set()
        self._anchors = 0

    def clear(self) -> None:
        self.faults.clear()
        self._units.clear()
        self._anchors = 0

    def healthy(self, unit: str) -> bool:
        """False once ``unit`` (a sensor, or ``motor`` / ``servo``: any of them) has been found
        failed (SYS_STATUS health bits)."""
        return unit not in self._units and not any(k.startswith(unit + ":") for k in self._units)

    def update(self, t_us: int, sensor_faults, starved_fix: bool,
               imu_failed: str | None, imu_cause: str = "off", reanchors=()) -> list[DetectedFault]:
        """The failures new at this step.

        Parameters
        ----------
        t_us : the step's time [µs].
        sensor_faults : the estimator's failed aiding sensors, ``(unit, cause, time_us)``
            (:meth:`autopilot.estimation.ekf.Navig8EKF.sensor_faults`).
        starved_fix : the estimator's fix starvation (the fix gone).
        imu_failed : with the IMU starved, the part of the last sample that was not finite
            (``gyro`` or ``accel``), else None.
        imu_cause : why ``imu_failed`` failed: ``off`` (starved), ``stuck`` or ``garbage``
            (:class:`autopilot.estimation.imu_check.ImuPlausibility`).
        reanchors : every re-anchoring of the fix so far, ``(time_us, jump, announced)``
            (:meth:`autopilot.estimation.ekf.Navig8EKF.fix_reanchors`); each new one is reported
            once (``Vision position reset: 1.00 m``, PX4's words for a vision reset), listed as
            a ``wrong`` fix, and leaves the fix healthy: it is fused on.
        """
        new: list[DetectedFault] = []
        while self._anchors < len(reanchors):
            when, jump, _announced = reanchors[self._anchors]
            self._anchors += 1
            size = float(sum(float(j) * float(j) for j in jump)) ** 0.5
            f = DetectedFault("vio", 1, "wrong", int(when), REANCHOR_ACTION,
                              f"Vision position reset: {size:.2f} m")
            self.faults.append(f)
            new.append(f)
        for unit, cause, when in sensor_faults:
            self._add(new, unit, cause, int(when))
        if starved_fix:
            self._add(new, "vio", "off", t_us)
        if imu_failed is not None:
            self._add(new, imu_failed, imu_cause, t_us)
        return new

    def add_actuator(self, unit: str, instance: int, kind: str, t_us: int) -> DetectedFault | None:
        """A failed motor or servo (``kind`` stuck or off), found at ``t_us``; None if known."""
        key = f"{unit}:{instance}"
        if key in self._units:
            return None
        self._units.add(key)
        name = _ACT_NAME[unit]
        what = _ACT_WHAT.get(kind, "no response")
        how = "flying on its pitch" if unit == "motor" and kind != "off" else (
            "flying on its speed" if unit == "blade" else "flying around it")
        if (unit, kind) == ("servo", "slow"):   # its lag taken out of its command (design.md §5.4)
            how = "leading its command"
        if (unit, kind) == ("motor", "off"):   # a dead rotor is beyond the airframe (design.md §5.4)
            how = "terminating"
        action = actuator_action(unit, kind)
        f = DetectedFault(unit, instance, kind, int(t_us), action,
                          f"{name} {instance} failure: {what}, {how}")
        self.faults.append(f)
        return f

    def _add(self, new: list, unit: str, cause: str, t_us: int) -> None:
        if unit in self._units:
            return
        self._units.add(unit)
        text = f"{_PX4_NAME[unit]} #0 fail: {_PX4_CAUSE.get(cause, cause.upper())}!"
        f = DetectedFault(unit, 1, cause, t_us, CAUSE_ACTIONS.get((unit, cause), ACTIONS[unit]), text)
        self.faults.append(f)
        new.append(f)
