"""A flight's outcome: ``ok``, ``failsafe:<kind>``, ``diverged`` or ``exception:<Type>`` (design.md §7.1).

* ``failsafe:<kind>``: the autopilot reported a failsafe (in-process: the commander's failsafe
  monitor on the same inputs; over UDP: its ``Failsafe: <text> - <action>`` STATUSTEXT); kind is
  the condition name of :data:`autopilot.commander.failsafe.CONDITIONS`. The first one counts.
* ``diverged``: no failsafe, and the ground truth left the flight (:func:`diverged_at`): a
  non-finite sample, a position error above :data:`DIVERGED_POS_ERROR_M`, a tilt (body z from
  world z) above :data:`DIVERGED_TILT_RAD`, or a height below :data:`GROUND_CONTACT_M` (every case
  flies its path at the 5 m hover height and lands only after it).
* ``exception:<Type>``: an exception escaped the in-process flight (its message goes beside it).
"""

from __future__ import annotations

import math
import re

import numpy as np

from autopilot.commander.failsafe import CONDITION_TEXT

__all__ = ["DIVERGED_POS_ERROR_M", "DIVERGED_TILT_RAD", "GROUND_CONTACT_M", "diverged_at",
           "sample_diverged", "failsafe_kind", "flight_outcome"]

#: Position error bound [m]: the hover height (an error that large can reach the ground), ~250x
#: Table 4's largest RMSE axis (x, 0.0204 m): a lost vehicle, not a poor track.
DIVERGED_POS_ERROR_M = 5.0
#: Tilt bound [rad]: 90°, the body z axis below the horizon (the vehicle is on its side or inverted).
DIVERGED_TILT_RAD = math.pi / 2
#: Height [m] below which the vehicle is on the ground (the path flies at the 5 m hover height).
GROUND_CONTACT_M = 0.05

_FAILSAFE_RE = re.compile(r"^Failsafe: (.+) - \w+$")
_KIND_BY_TEXT = {text: kind for kind, text in CONDITION_TEXT.items()}


def failsafe_kind(statustext: str) -> str | None:
    """The condition name of a ``Failsafe: <text> - <action>`` STATUSTEXT, else None."""
    m = _FAILSAFE_RE.match(statustext.strip())
    return None if m is None else _KIND_BY_TEXT.get(m.group(1))


def sample_diverged(pos_W, q_WB, pos_d_W) -> str | None:
    """:func:`diverged_at` for one sample (the in-process loop's per-step check): the reason, or None.

    pos_W, pos_d_W : true and desired position W [m]; q_WB : true attitude (scalar first)."""
    x, y, z = float(pos_W[0]), float(pos_W[1]), float(pos_W[2])
    qw, qx, qy, qz = (float(v) for v in q_WB)
    if not all(math.isfinite(v) for v in (x, y, z, qw, qx, qy, qz)):
        return "non-finite truth state"
    if math.dist((x, y, z), (float(pos_d_W[0]), float(pos_d_W[1]), float(pos_d_W[2]))) > DIVERGED_POS_ERROR_M:
        return f"position error above {DIVERGED_POS_ERROR_M:g} m"
    n2 = qw * qw + qx * qx + qy * qy + qz * qz
    if 1.0 - 2.0 * (qx * qx + qy * qy) / n2 < math.cos(DIVERGED_TILT_RAD) - 1e-12:  # R_WB[2, 2]
        return "tilt above 90 deg"
    if z < GROUND_CONTACT_M:
        return "ground contact during the path"
    return None


def diverged_at(pos_W: np.ndarray, euler: np.ndarray, pos_d_W: np.ndarray) -> tuple[int, str] | None:
    """The first sample (index, reason) where the true state left the flight (module docstring).

    pos_W, pos_d_W : (N, 3) true and desired position W [m]; euler : (N, 3) true ZYX angles [rad]."""
    pos_W, euler, pos_d_W = (np.asarray(a, dtype=float).reshape(-1, 3) for a in (pos_W, euler, pos_d_W))
    if len(pos_W) == 0:
        return None
    bad_num = ~np.all(np.isfinite(pos_W) & np.isfinite(euler), axis=1)
    with np.errstate(invalid="ignore"):
        err = np.linalg.norm(pos_W - pos_d_W, axis=1)
        cos_tilt = np.cos(euler[:, 0]) * np.cos(euler[:, 1])  # body z . world z (ZYX angles)
        checks = ((bad_num, "non-finite truth state"),
                  (err > DIVERGED_POS_ERROR_M, f"position error above {DIVERGED_POS_ERROR_M:g} m"),
                  (cos_tilt < math.cos(DIVERGED_TILT_RAD) - 1e-12, "tilt above 90 deg"),
                  (pos_W[:, 2] < GROUND_CONTACT_M, "ground contact during the path"))
    first: tuple[int, str] | None = None
    for mask, reason in checks:
        idx = np.flatnonzero(mask)
        if len(idx) and (first is None or idx[0] < first[0]):
            first = (int(idx[0]), reason)
    return first


def flight_outcome(failsafes: list[str], diverged: bool, exception: BaseException | None = None) -> str:
    """``exception:<Type>`` > ``failsafe:<first kind>`` > ``diverged`` > ``ok``."""
    if exception is not None:
        return f"exception:{type(exception).__name__}"
    if failsafes:
        return f"failsafe:{failsafes[0]}"
    return "diverged" if diverged else "ok"
