"""The commander's commands (design.md §6.2): what the MAVLink command and mode services call,
each answering with a MAV_RESULT. Mixed into :class:`autopilot.commander.vehicle.Vehicle`,
whose state they read and change; the preconditions are PX4's (arm only when the pre-arm
checks pass unless forced, disarm only landed unless forced, take off only on the ground,
reposition only in flight).
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.modes import FlightMode, mode_from_px4

__all__ = ["Commands"]

A = mavlink  # short alias for MAV_RESULT_* / MAV_SEVERITY_*


class Commands:
    """The command methods of :class:`~autopilot.commander.vehicle.Vehicle` (module doc)."""

    def arm(self, now_us: int, force: bool = False) -> int:
        if self.armed:
            return A.MAV_RESULT_ACCEPTED
        fails = self.prearm_failures()
        if fails and not force:
            self.event("Arming denied: " + ", ".join(fails), A.MAV_SEVERITY_CRITICAL)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = True
        self._disarm.on_arm(now_us)
        self.navigator.reset()
        self.event("Armed" + (" (forced)" if force else ""))
        self.navigator.on_arm(now_us)
        return A.MAV_RESULT_ACCEPTED

    def disarm(self, now_us: int, force: bool = False, reason: str = "") -> int:
        if not self.armed:
            return A.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            self.event("Disarming denied: not landed", A.MAV_SEVERITY_CRITICAL)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = False
        self.navigator.reset()
        self._off.scheduled_until_us = None  # a disarm ends a scheduled flight: the gate lets go
        self.event("Disarmed" + (f" ({reason})" if reason else ""))
        return A.MAV_RESULT_ACCEPTED

    def set_mode(self, main: int, sub: int) -> int:
        """DO_SET_MODE / SET_MODE with a PX4 (main, sub) pair."""
        mode = mode_from_px4(main, sub)
        if mode is None:
            return A.MAV_RESULT_DENIED
        return self.set_flight_mode(mode)

    def set_flight_mode(self, mode: FlightMode, user: bool = True) -> int:
        if mode is FlightMode.OFFBOARD and not self._offboard_stream_ok():
            self.event("Offboard denied: no setpoint stream", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        if mode is FlightMode.MISSION and not self._has_mission():
            self.event("Mission denied: no mission", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        if mode is FlightMode.TAKEOFF:
            return self.takeoff(None)
        if user:
            self.intended_mode = mode
        if mode is not self.mode:
            self._enter(mode)
        return A.MAV_RESULT_ACCEPTED

    def takeoff(self, alt_m: float | None) -> int:
        """Climb ``alt_m`` above the takeoff point (None/NaN/0: MIS_TAKEOFF_ALT). Accepted on
        the ground armed or not (the climb starts when armed, PX4 behaviour)."""
        if alt_m is None or math.isnan(alt_m) or alt_m == 0.0:
            alt_m = self.params["MIS_TAKEOFF_ALT"]
        if not math.isfinite(alt_m) or alt_m < 0.0:
            return A.MAV_RESULT_DENIED
        if not self.landed:
            self.event("Takeoff denied: already flying", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        self.navigator.takeoff_alt = float(alt_m)
        self.intended_mode = FlightMode.TAKEOFF
        self._enter(FlightMode.TAKEOFF)
        return A.MAV_RESULT_ACCEPTED

    def land(self) -> int:
        return self.set_flight_mode(FlightMode.LAND)

    def rtl(self) -> int:
        return self.set_flight_mode(FlightMode.RTL)

    def reposition(self, pos_W, psi: float = math.nan, speed: float | None = None) -> int:
        """Fly to ``pos_W`` (NaN components: keep the current target's) and hold there, in
        AUTO.LOITER (PX4's DO_REPOSITION). Only when flying."""
        if not self.armed or self.landed:
            self.event("Reposition denied: not flying", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        if self.mode is not FlightMode.LOITER:
            self.intended_mode = FlightMode.LOITER
            self._enter(FlightMode.LOITER)
        self.navigator.reposition(pos_W, psi, speed)
        return A.MAV_RESULT_ACCEPTED
