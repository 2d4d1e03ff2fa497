"""MAV_CMD_INJECT_FAILURE from a ground station, relayed to the plant (design.md §3.9).

PX4's convention: the command is refused (MAV_RESULT_DENIED) unless the parameter
``SYS_FAILURE_EN`` is 1, so no ground station can fail a vehicle by accident. With it, the
fields are checked (param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance, 0 for all: each
a finite small integer naming a unit this vehicle has, a type with a meaning for it, an
instance it has: :mod:`autopilot.model.failures`), and a valid one is relayed to the plant over
the simulator link (:meth:`autopilot.mavlink.simlink.SimLink.send_failure`, the same command in
a COMMAND_LONG; docs/mavlink.md) and ACCEPTED; the plant fails the unit from its next step. A
field that means nothing is DENIED, FAILURE_TYPE_OK (restoring a unit: a failure here is
physical and stays) too; no plant heard from yet is TEMPORARILY_REJECTED. Each accepted
injection is said once in a STATUSTEXT (``Failure injected: motor 2 stuck``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from autopilot.mavlink.service import mavlink
from autopilot.model.failures import SUPPORTED, UNITS, type_of_mav, unit_of_mav
from autopilot.params.store import ParamStore

__all__ = ["FailureInjection", "check_inject"]

M = mavlink


def _small_int(v) -> int | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(f) or f != int(f) or not 0 <= f <= 255:
        return None
    return int(f)


def check_inject(p1, p2, p3) -> tuple[str, str, int] | None:
    """``(unit, type, instance)`` of MAV_CMD_INJECT_FAILURE's params 1-3, None if they mean
    nothing for this vehicle (module docstring)."""
    u, t, i = _small_int(p1), _small_int(p2), _small_int(p3)
    if u is None or t is None or i is None:
        return None
    unit, ftype = unit_of_mav(u), type_of_mav(t)
    if unit is None or ftype is None or ftype not in SUPPORTED[unit]:
        return None
    if i != 0 and i not in UNITS[unit]:
        return None
    return unit, ftype, i


class FailureInjection:
    """The MAV_CMD_INJECT_FAILURE handler (module docstring).

    Parameters
    ----------
    params : the parameter store (``SYS_FAILURE_EN``).
    relay : sends ``(unit, type, instance)`` MAVLink values to the plant; False if it could not.
    say : reports a text to the ground stations (STATUSTEXT).
    """

    def __init__(self, params: ParamStore, relay: Callable[[int, int, int], bool],
                 say: Callable[[str], None]):
        self.params, self.relay, self.say = params, relay, say
        self.injected: list[tuple[str, str, int]] = []

    def handle(self, r) -> int:
        """The MAV_RESULT of one request (``r.params``: the command's seven parameters)."""
        if int(self.params["SYS_FAILURE_EN"]) != 1:
            return M.MAV_RESULT_DENIED
        got = check_inject(r.params[0], r.params[1], r.params[2])
        if got is None:
            return M.MAV_RESULT_DENIED
        unit, ftype, inst = got
        if not self.relay(int(r.params[0]), int(r.params[1]), inst):
            return M.MAV_RESULT_TEMPORARILY_REJECTED
        self.injected.append(got)
        self.say(f"Failure injected: {unit} {inst if inst else 'all'} {ftype}")
        return M.MAV_RESULT_ACCEPTED
