"""Landed detection (design.md §6.2; PX4 ``land_detector`` in spirit). Pure.

The vehicle is *landed* once its estimated height above the ground plane (the home altitude,
W z = 0) is below LNDMC_ALT_GND and its vertical speed magnitude below LNDMC_Z_VEL_MAX,
continuously for LNDMC_TRIG_TIME (vehicle time). It is *in the air* as soon as either
condition fails, unless the rotors are at ground idle (armed with no reference, e.g. the seconds
between a landing and the auto-disarm): idle rotors cannot lift the vehicle, so an in-air
reading then is the estimate's (a touchdown shock, a fix rejected), not the vehicle's, and a
landed vehicle stays landed (PX4's land detector likewise leaves "landed" only with thrust). The
detector starts landed (the vehicle boots on the ground).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from autopilot.model.datatypes import NavState
from autopilot.params.store import ParamStore

__all__ = ["LandDetector", "landed_state"]


class LandDetector:
    """``update(now_us, nav)`` -> True when the landing was detected in this step."""

    def __init__(self, params: ParamStore):
        self.params = params
        self.landed = True
        self._since_us: int | None = None

    def reset(self) -> None:
        self._since_us = None

    def update(self, now_us: int, nav: NavState | None, idle: bool = False) -> bool:
        """``idle``: the rotors are at ground idle (armed, no reference): a landed vehicle stays landed."""
        if nav is None:
            return False
        p = self.params
        cond = nav.pos_W[2] < p["LNDMC_ALT_GND"] and abs(nav.vel_W[2]) < p["LNDMC_Z_VEL_MAX"]
        if not cond:
            if idle and self.landed:
                self._since_us = None
                return False
            self._since_us = None
            self.landed = False
            return False
        if self._since_us is None:
            self._since_us = now_us
        if not self.landed and now_us - self._since_us >= p["LNDMC_TRIG_TIME"] * 1e6:
            self.landed = True
            return True
        return False


def landed_state(armed: bool, landed: bool, taking_off: bool, landing: bool) -> int:
    """MAV_LANDED_STATE from the detector's ``landed`` and the flight phase (``taking_off``: the
    takeoff climb; ``landing``: a landing mode or phase). A disarmed vehicle reports ON_GROUND
    whatever the detector says (PX4: "when not armed, consider to be landed"): an estimate
    drifting on the ground after the disarm must not show a parked vehicle in the air. The
    detector itself keeps the estimate's view, for the pre-arm check and a vehicle disarmed in
    the air."""
    if not armed:
        return mavlink.MAV_LANDED_STATE_ON_GROUND
    if taking_off:
        return mavlink.MAV_LANDED_STATE_TAKEOFF
    if not landed and landing:
        return mavlink.MAV_LANDED_STATE_LANDING
    return mavlink.MAV_LANDED_STATE_ON_GROUND if landed else mavlink.MAV_LANDED_STATE_IN_AIR
