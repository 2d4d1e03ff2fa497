"""The navigator: the reference each flight mode flies (design.md §6.2, §8).

Pure, like the commander that owns it (:class:`autopilot.commander.vehicle.Vehicle`): each
vehicle step the armed commander asks :meth:`Navigator.reference` for the reference of its
current mode, and it tells the navigator of every mode entry (:meth:`Navigator.enter`), every
arm (:meth:`Navigator.on_arm`) and every reset (:meth:`Navigator.reset`). Everything is in the
paper's W frame (x north, y west, z up) about the home point, the ground is z = 0.

POSCTL and AUTO.LOITER hold a captured target (on the ground: idle, no reference); AUTO.TAKEOFF
climbs to the takeoff altitude above the takeoff point, then switches the vehicle to AUTO.LOITER;
AUTO.LAND descends at MPC_LAND_SPEED; AUTO.RTL climbs to RTL_RETURN_ALT, flies home and lands;
AUTO.MISSION follows the executor's MissionStep (a mission done without a landing switches to
AUTO.LOITER); OFFBOARD tracks the queued setpoints (:class:`~autopilot.navigation.setpoints.
OffboardInput`). The other modes' references are shaped by
:class:`~autopilot.navigation.setpoints.ReferenceShaper` within the mode's MotionLimits.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from autopilot.commander.modes import FlightMode
from autopilot.model.datatypes import NavState, Reference
from autopilot.navigation.setpoints import MotionLimits, OffboardInput, ReferenceShaper
from autopilot.params.store import ParamStore

__all__ = ["Navigator", "MissionSource", "VehicleView"]


class MissionSource(Protocol):
    """What the navigator needs from ``autopilot.navigation.mission.MissionExecutor``."""

    def has_mission(self) -> bool: ...

    def start(self, now_us: int, nav: NavState | None) -> None: ...

    def update(self, now_us: int, nav: NavState | None): ...  # -> MissionStep


class VehicleView(Protocol):
    """What the navigator reads of the commander, and what it asks of it."""

    mode: FlightMode
    armed: bool

    @property
    def landed(self) -> bool: ...

    @property
    def nav(self) -> NavState | None: ...

    def switch_mode(self, mode: FlightMode) -> None: ...

    def event(self, text: str) -> None: ...


class Navigator:
    """Reference generation per mode (module doc). ``vehicle`` is the commander."""

    def __init__(self, params: ParamStore, vehicle: VehicleView, mission: MissionSource | None = None):
        self.params, self.mission = params, mission
        self._v = vehicle
        self._shaper = ReferenceShaper(params)
        self.last_ref: Reference | None = None  # the reference of the previous step (None: idle)
        self._target: np.ndarray | None = None  # hold / takeoff / land / leg target, W
        self._target_psi: float | None = None
        self._speed: float | None = None  # reposition / mission speed override [m/s]
        self.takeoff_alt: float | None = None
        self.phase = ""  # RTL: climb | return | land; TAKEOFF: climb
        self.offboard = OffboardInput(int(params["COM_OF_QUEUE_MAX"]))
        self.mission_step = None  # the executor's MissionStep of the last AUTO.MISSION step
        self.mission_landing = False

    def _nav_pos(self) -> np.ndarray:
        nav = self._v.nav
        if nav is not None:
            return np.array(nav.pos_W, dtype=float)
        return np.zeros(3)

    def _nav_psi(self) -> float:
        nav = self._v.nav
        return float(nav.euler[2]) if nav is not None else 0.0

    # --- told by the commander ------------------------------------------------------------------
    def enter(self, mode: FlightMode, prev: FlightMode, now_us: int | None) -> None:
        """The vehicle has just switched from ``prev`` to ``mode`` (at its latest step's time
        ``now_us``, None before the first): capture the mode's target."""
        v = self._v
        self.phase, self._speed = "", None
        self.mission_landing = False
        self._target_psi = self.last_ref.psi if self.last_ref is not None else self._nav_psi()
        if mode in (FlightMode.LOITER, FlightMode.POSCTL):
            self._target = None if v.landed else self._nav_pos()
        elif mode is FlightMode.LAND:
            p = self._nav_pos()
            self._target = np.array([p[0], p[1], 0.0])
        elif mode is FlightMode.RTL:
            p = self._nav_pos()
            if v.landed:
                self.phase, self._target = "land", np.array([p[0], p[1], 0.0])
            else:
                self.phase = "climb"
                self._target = np.array([p[0], p[1], max(p[2], self.params["RTL_RETURN_ALT"])])
        elif mode is FlightMode.TAKEOFF:
            self._target, self.phase = None, "climb"
        elif mode is FlightMode.OFFBOARD:
            self._shaper.reset()  # leaving OFFBOARD re-seeds it from the offboard reference
            self.offboard.start(self.last_ref or self.hold_reference())
        elif mode is FlightMode.MISSION and v.armed and self.mission is not None:
            self.mission.start(now_us or 0, v.nav)
        if prev is FlightMode.OFFBOARD and mode is not FlightMode.OFFBOARD:
            self.offboard.stop()
        if mode is FlightMode.LAND or mode is FlightMode.RTL:
            # a landing ends a scheduled flight, as a disarm does: the clock is not held for
            # setpoints past it (a script's stream ends with its land command; a new stream
            # scheduled ahead starts a new schedule)
            self.offboard.scheduled_until_us = None

    def on_arm(self, now_us: int) -> None:
        """The vehicle has just armed (after :meth:`reset`)."""
        mode = self._v.mode
        if mode is FlightMode.MISSION and self.mission is not None:
            self.mission.start(now_us, self._v.nav)
        if mode in (FlightMode.LOITER, FlightMode.POSCTL):
            self._target = None

    def reposition(self, pos_W, psi: float, speed: float | None) -> None:
        """Hold at ``pos_W`` (NaN components: keep the current target's), heading ``psi`` unless
        NaN, at ``speed`` (None or <= 0: the default)."""
        base = self._target if self._target is not None else self._nav_pos()
        pos = np.asarray(pos_W, dtype=float)
        self._target = np.where(np.isnan(pos), base, pos)
        if not math.isnan(psi):
            self._target_psi = float(psi)
        self._speed = speed if speed is not None and speed > 0 else None

    def hold_reference(self) -> Reference:
        z3 = np.zeros(3)
        return Reference(pos_W=self._nav_pos(), vel_W=z3, acc_W=z3, psi=self._nav_psi())

    def reset(self) -> None:
        """Forget the reference (armed, disarmed, restarted): the next one starts from the estimate."""
        self._shaper.reset()
        self.last_ref = None
        self.offboard.stop()
        if self._v.mode is FlightMode.OFFBOARD:
            self.offboard.start(self.hold_reference())

    def settle(self, ref: Reference | None) -> None:
        """This step's final reference (None: idle, the next reference starts from the estimate at rest)."""
        if ref is None:
            self._shaper.reset()
        self.last_ref = ref

    # --- reference generation ------------------------------------------------------------------
    def _profile_ref(self, target, dt: float, lim: MotionLimits, psi: float | None) -> Reference:
        self._shaper.seed(self.last_ref, self._nav_pos(), self._nav_psi())
        if psi is not None:
            self._target_psi = psi
        return self._shaper.step(target, self._target_psi, dt, lim)

    def reference(self, now_us: int, dt: float) -> Reference | None:
        """The armed vehicle's reference of this step in its current mode (None: idle)."""
        p, v = self.params, self._v
        if v.mode is FlightMode.OFFBOARD:
            if self.offboard.tracker is None:
                self.offboard.start(self.last_ref or self.hold_reference())
            return self.offboard.tracker.reference(now_us)
        if v.mode in (FlightMode.LOITER, FlightMode.POSCTL):
            if v.landed:  # holding on the ground: idle (a flying hold is never "landed")
                self._target = None
                return None
            if self._target is None:
                self._target = self._nav_pos()
            return self._profile_ref(self._target, dt, MotionLimits.from_params(p, v_xy=self._speed), None)
        if v.mode is FlightMode.TAKEOFF:
            return self._takeoff_ref(dt)
        if v.mode is FlightMode.LAND:
            return self._land_ref(dt)
        if v.mode is FlightMode.RTL:
            return self._rtl_ref(dt, MotionLimits.from_params(p, v_xy=self._speed))
        if v.mode is FlightMode.MISSION:
            return self._mission_ref(now_us, dt)
        return None

    def _takeoff_ref(self, dt: float) -> Reference:
        p, v = self.params, self._v
        if self._target is None:
            p0 = self._nav_pos()
            alt = self.takeoff_alt if self.takeoff_alt is not None else p["MIS_TAKEOFF_ALT"]
            self._target = np.array([p0[0], p0[1], p0[2] + alt])
            v.event(f"Takeoff to {alt:.1f} m")
        tko = MotionLimits.from_params(p, v_up=p["MPC_TKO_SPEED"])
        ref = self._profile_ref(self._target, dt, tko, None)
        nav = v.nav
        if (nav is not None and abs(nav.pos_W[2] - self._target[2]) < p["NAV_ACC_RAD"]
                and self._shaper.distance(self._target) < p["NAV_ACC_RAD"]):
            target = self._target
            v.switch_mode(FlightMode.LOITER)
            self._target = target
        return ref

    def _land_ref(self, dt: float) -> Reference | None:
        if self._v.landed:
            return None
        lim = MotionLimits.from_params(self.params, v_down=self.params["MPC_LAND_SPEED"])
        return self._profile_ref(self._target, dt, lim, None)

    def _rtl_ref(self, dt: float, lim: MotionLimits) -> Reference | None:
        p = self.params
        if self.phase == "land":
            return self._land_ref(dt)
        ref = self._profile_ref(self._target, dt, lim, None)
        if self._shaper.distance(self._target) < p["NAV_ACC_RAD"]:
            if self.phase == "climb":
                self.phase = "return"
                self._target = np.array([0.0, 0.0, self._target[2]])
            elif self.phase == "return":
                self.phase = "land"
                self._target = np.array([0.0, 0.0, 0.0])
        return ref

    def _mission_ref(self, now_us: int, dt: float) -> Reference | None:
        """AUTO.MISSION: follow the executor's MissionStep. A mission that ends with a landing
        stays in AUTO.MISSION until the landed detector confirms and auto-disarm follows;
        otherwise 'done' switches to AUTO.LOITER (PX4 behaviour)."""
        p, v = self.params, self._v
        if self.mission is None:
            return None
        step = self.mission.update(now_us, v.nav)
        self.mission_step = step
        if step.action == "done" and not self.mission_landing:
            v.switch_mode(FlightMode.LOITER)
            v.event("Mission finished")
            return self.reference(now_us, dt)
        self.mission_landing = step.action in ("land", "done")
        if self.mission_landing:
            if v.landed:
                return None
            if step.action == "land" or self._target is None:
                t = self._nav_pos() if step.target_pos_W is None else np.asarray(step.target_pos_W, float)
                self._target = np.array([t[0], t[1], min(float(t[2]), 0.0) if step.target_pos_W is not None
                                         else 0.0])
            lim = MotionLimits.from_params(p, v_down=p["MPC_LAND_SPEED"])
            return self._profile_ref(self._target, dt, lim, step.yaw)
        target = self._nav_pos() if step.target_pos_W is None else np.asarray(step.target_pos_W, dtype=float)
        self._target = target
        if step.action == "takeoff":
            lim = MotionLimits.from_params(p, v_up=p["MPC_TKO_SPEED"])
        else:
            lim = MotionLimits.from_params(p, v_xy=step.speed if step.speed else None)
        return self._profile_ref(target, dt, lim, step.yaw)
