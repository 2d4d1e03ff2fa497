"""Failsafe detection (design.md §6.2; docs/mavlink.md "Failsafes"). Pure: values in, triggers out.

Six conditions, each with a timeout counted in vehicle time and an action parameter:

=====================  ==========================================  ================  ===========
condition              fires when                                  timeout           action
=====================  ==========================================  ================  ===========
gcs_loss               a ground station was seen, then no          COM_DL_LOSS_T     NAV_DLL_ACT
                       GCS HEARTBEAT for the timeout
offboard_loss          in OFFBOARD, no setpoint received or        COM_OF_LOSS_T     COM_OBL_ACT
                       applied for the timeout
sim_link_loss          the shell reports the plant link down       COM_SIM_LOSS_T    COM_SIM_LOSS_ACT
                       (it counts the timeout, in scaled wall
                       time, since no sensor step arrives, and
                       runs the check at once: Vehicle.sim_link_lost)
estimator_failure      the estimator, once ok, reports not-ok      COM_EKF_FAIL_T    COM_EKF_ACT
                       for the timeout (the vehicle terminates
                       instead when the estimate is unusable and
                       COM_EKF_TERM = 1, design.md §5.2)
controller_failure     the flight core holds its command (an       COM_CTL_FAIL_T    COM_CTL_ACT
                       exception or a non-finite command) for
                       the timeout
actuator_failure       the flight core found a failed actuator     none              COM_ACT_FAIL_ACT
                       the path cannot be flown without (a stuck
                       tilt, a dead rotor: design.md §5.4)
geofence               horizontal distance from home >             none              GF_ACTION
                       GF_MAX_HOR_DIST or height > GF_MAX_VER_DIST
=====================  ==========================================  ================  ===========

A trigger is an edge: it fires once when its condition becomes true and re-arms when the
condition clears. The ground-station and offboard links run on the sender's wall clock: their
timeouts are multiplied by ``link_time_scale`` (vehicle seconds per wall second, >= 1, set by
the shell from the simulation speed), as design.md §6.2 asks (wall-clock links are scaled by the
speed factor). Actions are ordered by severity (none < hold < RTL < land < disarm).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from autopilot.commander.modes import FlightMode
from autopilot.params.store import ParamStore

__all__ = ["FailsafeAction", "FailsafeInputs", "FailsafeTrigger", "FailsafeMonitor", "CONDITIONS",
           "FAILSAFE_MODES", "CONDITION_TEXT"]


class FailsafeAction(enum.IntEnum):
    """Value of the *_ACT / GF_ACTION parameters; the order is the severity."""

    NONE = 0
    HOLD = 1
    RTL = 2
    LAND = 3
    DISARM = 4


#: The mode a flying vehicle switches to for an action (DISARM disarms; a landed vehicle disarms).
FAILSAFE_MODES = {FailsafeAction.HOLD: FlightMode.LOITER, FailsafeAction.RTL: FlightMode.RTL,
                  FailsafeAction.LAND: FlightMode.LAND}

#: condition name -> (timeout parameter or None, action parameter)
CONDITIONS: dict[str, tuple[str | None, str]] = {
    "gcs_loss": ("COM_DL_LOSS_T", "NAV_DLL_ACT"),
    "offboard_loss": ("COM_OF_LOSS_T", "COM_OBL_ACT"),
    "sim_link_loss": (None, "COM_SIM_LOSS_ACT"),
    "estimator_failure": ("COM_EKF_FAIL_T", "COM_EKF_ACT"),
    "controller_failure": ("COM_CTL_FAIL_T", "COM_CTL_ACT"),
    "actuator_failure": (None, "COM_ACT_FAIL_ACT"),
    "geofence": (None, "GF_ACTION"),
}

_TEXT = {
    "gcs_loss": "Ground station link lost",
    "offboard_loss": "Offboard setpoints lost",
    "sim_link_loss": "Simulator link lost",
    "estimator_failure": "Estimator failure",
    "controller_failure": "Controller failure",
    "actuator_failure": "Actuator failure",
    "geofence": "Geofence breached",
}
#: condition name -> the text of its ``Failsafe: <text> - <action>`` STATUSTEXT (ground stations map it back)
CONDITION_TEXT: dict[str, str] = _TEXT


@dataclass(slots=True)
class FailsafeInputs:
    """What the monitor looks at in one step. Times in µs of vehicle time; None = never."""

    now_us: int
    gcs_last_us: int | None
    offboard_active: bool
    offboard_last_us: int | None
    sim_link_ok: bool
    estimator_ok: bool
    pos_W: np.ndarray | None  # about home (W origin), ground plane z = 0
    link_time_scale: float = 1.0  # vehicle seconds per wall second, for the wall-clock links
    controller_ok: bool = True
    actuator_ok: bool = True  # no failed actuator the path cannot be flown without


@dataclass(frozen=True)
class FailsafeTrigger:
    condition: str
    action: FailsafeAction
    text: str


class FailsafeMonitor:
    """Edge-triggered failsafe conditions (module doc)."""

    def __init__(self, params: ParamStore):
        self.params = params
        self.active: dict[str, bool] = {c: False for c in CONDITIONS}
        #: the conditions now true, in CONDITIONS order (updated when one changes)
        self.active_conditions: tuple[str, ...] = ()
        self._ekf_bad_since: int | None = None
        self._ekf_was_ok = False  # a not-yet-converged estimator is not a failure
        self._ctl_bad_since: int | None = None

    def _timeout_us(self, name: str) -> int:
        return int(round(self.params[name] * 1e6))

    def update(self, x: FailsafeInputs) -> list[FailsafeTrigger]:
        """Conditions that became true in this step, most severe action first."""
        return self.check(x.now_us, x.gcs_last_us, x.offboard_active, x.offboard_last_us, x.sim_link_ok,
                          x.estimator_ok, x.pos_W, x.link_time_scale, x.controller_ok,
                          x.actuator_ok)

    def check(self, now_us: int, gcs_last_us: int | None, offboard_active: bool, offboard_last_us: int | None,
              sim_link_ok: bool, estimator_ok: bool, pos_W, link_time_scale: float = 1.0,
              controller_ok: bool = True, actuator_ok: bool = True) -> list[FailsafeTrigger]:
        """:meth:`update` with the fields of :class:`FailsafeInputs` as arguments (the vehicle's
        per-step call: no inputs object; Python scalars)."""
        p = self.params
        k = max(1.0, link_time_scale)
        gcs = gcs_last_us is not None and now_us - gcs_last_us > k * self._timeout_us("COM_DL_LOSS_T")
        off = offboard_active and (offboard_last_us is None
                                   or now_us - offboard_last_us > k * self._timeout_us("COM_OF_LOSS_T"))
        if estimator_ok:
            self._ekf_bad_since = None
            self._ekf_was_ok = True
        elif self._ekf_was_ok and self._ekf_bad_since is None:
            self._ekf_bad_since = now_us
        bad = self._ekf_bad_since
        ekf = bad is not None and now_us - bad >= self._timeout_us("COM_EKF_FAIL_T")
        if controller_ok:
            self._ctl_bad_since = None
        elif self._ctl_bad_since is None:
            self._ctl_bad_since = now_us
        cbad = self._ctl_bad_since
        ctl = cbad is not None and now_us - cbad >= self._timeout_us("COM_CTL_FAIL_T")
        fence = False
        if pos_W is not None:
            r, h = p["GF_MAX_HOR_DIST"], p["GF_MAX_VER_DIST"]
            if r > 0 or h > 0:
                px, py, pz = pos_W.tolist() if type(pos_W) is np.ndarray else (float(v) for v in pos_W)
                fence = (r > 0 and math.hypot(px, py) > r) or (h > 0 and pz > h)
        active = self.active
        out = None
        changed = False
        for name, now_true in (("gcs_loss", gcs), ("offboard_loss", off), ("sim_link_loss", not sim_link_ok),
                               ("estimator_failure", ekf), ("controller_failure", ctl),
                               ("actuator_failure", not actuator_ok), ("geofence", fence)):
            was = active[name]
            if now_true == was:
                continue
            now_true = bool(now_true)
            if now_true:
                action = FailsafeAction(int(p[CONDITIONS[name][1]]))
                if out is None:
                    out = []
                out.append(FailsafeTrigger(name, action, _TEXT[name]))
            active[name] = now_true
            changed = True
        if changed:
            self.active_conditions = tuple(n for n, a in active.items() if a)
        if out is None:
            return _NO_TRIGGERS
        out.sort(key=lambda t: -int(t.action))
        return out

    @property
    def any_active(self) -> bool:
        return bool(self.active_conditions)


_NO_TRIGGERS: list = []  # (never appended to)
