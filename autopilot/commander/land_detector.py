"""Landed detection (DESIGN §6.2; PX4 ``land_detector`` in spirit). Pure.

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

from autopilot.model.datatypes import NavState
from autopilot.params.store import ParamStore

__all__ = ["LandDetector"]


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
