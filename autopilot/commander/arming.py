"""Arming rules of the commander (design.md §6.2): the pre-arm checks and PX4's auto-disarm. Pure.

:func:`prearm_failures` lists why the vehicle may not arm now (empty: it may). :class:`AutoDisarm`
disarms after any landing (the land detector firing while armed, in any mode, or the touchdown
of a landing mode) once COM_DISARM_LAND has passed, and a vehicle armed at ground idle that
has not taken off after COM_DISARM_PRFLT (a wall-clock wait on the ground station, so scaled
by the link time scale), as PX4 does.
"""

from __future__ import annotations

from collections.abc import Callable

from autopilot.commander.modes import FlightMode
from autopilot.params.store import ParamStore

__all__ = ["prearm_failures", "AutoDisarm"]


def prearm_failures(estimator_ok: bool, sim_link_ok: bool, landed: bool, mode: FlightMode,
                    offboard_stream_ok: Callable[[], bool],
                    has_mission: Callable[[], bool]) -> tuple[str, ...]:
    """The reasons arming is refused. ``estimator_ok``: converged and a NavState given;
    ``offboard_stream_ok`` is asked in OFFBOARD only, ``has_mission`` in AUTO.MISSION only."""
    out = []
    if not estimator_ok:
        out.append("estimator not converged")
    if not sim_link_ok:
        out.append("simulator link down")
    if not landed:
        out.append("not landed")
    if mode is FlightMode.LAND or mode is FlightMode.RTL:
        out.append(f"cannot arm in {mode.name}")
    elif mode is FlightMode.OFFBOARD and not offboard_stream_ok():
        out.append("no offboard setpoint stream")
    elif mode is FlightMode.MISSION and not has_mission():
        out.append("no mission")
    return tuple(out) if out else ()


class AutoDisarm:
    """The timers of the auto-disarm (module doc); :meth:`check` once per armed step."""

    def __init__(self, params: ParamStore):
        self.params = params
        self.land_done_us: int | None = None  # when the landing was confirmed (the "Landed" event)
        self.touched_down = False  # the land detector fired while armed (a landing, any mode)
        self.idle_since_us: int | None = None  # armed at ground idle since

    def on_arm(self, now_us: int) -> None:
        self.touched_down = False
        self.idle_since_us = now_us
        self.land_done_us = None

    def reset(self) -> None:
        """The vehicle clock restarted."""
        self.idle_since_us = self.land_done_us = None

    def check(self, now_us: int, landed: bool, landing: bool, idle: bool, link_time_scale: float,
              event: Callable[[str], None]) -> str:
        """The reason to disarm at ``now_us`` ("": none). ``landing``: in a landing mode or phase;
        ``idle``: no reference this step; ``event`` reports the confirmed landing."""
        p = self.params
        if landed and (landing or self.touched_down):  # PX4: disarm after any landing
            if self.land_done_us is None:
                self.land_done_us = now_us
                event("Landed")
            if now_us - self.land_done_us >= p["COM_DISARM_LAND"] * 1e6:
                return "landed"
            return ""
        if landed and idle and p["COM_DISARM_PRFLT"] > 0:
            if self.idle_since_us is None:
                self.idle_since_us = now_us
            if now_us - self.idle_since_us >= p["COM_DISARM_PRFLT"] * link_time_scale * 1e6:
                return "no takeoff"
        else:
            self.idle_since_us = None
        return ""
