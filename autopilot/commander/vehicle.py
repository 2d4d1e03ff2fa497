"""The vehicle state machine: modes, arming, landed detection, failsafes (DESIGN §6.2, §8).

Pure: no sockets, no clocks. The process shell calls :meth:`Vehicle.step` once per vehicle
step (100 Hz, the HIL_SENSOR clock) and hands :attr:`VehicleOutput.ref` to the flight core;
the MAVLink services call the command methods, which answer with a MAV_RESULT. Everything is
in the paper's W frame (x north, y west, z up) about the home point, which is the W origin;
the ground is the plane z = 0 (home altitude). Headings are paper ψ = −yaw_NED.

Modes (PX4 numbers, :mod:`autopilot.commander.modes`): POSCTL and AUTO.LOITER hold a captured position
and heading (no RC here, so they behave alike); AUTO.TAKEOFF climbs to MIS_TAKEOFF_ALT (or
the commanded altitude) above the takeoff point, then switches to AUTO.LOITER; AUTO.LAND
descends at MPC_LAND_SPEED and disarms COM_DISARM_LAND after touchdown; AUTO.RTL climbs to
RTL_RETURN_ALT, flies home and lands; AUTO.MISSION follows
:class:`autopilot.navigation.mission.MissionExecutor`; OFFBOARD tracks the setpoints of
:mod:`autopilot.navigation.setpoints`. Armed on the ground in a hold mode the reference is None (motors
idle) and the vehicle disarms after COM_DISARM_PRFLT, as PX4 does; any landing (the land
detector firing while armed, in any mode) disarms after COM_DISARM_LAND.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.failsafe import FailsafeAction, FailsafeMonitor
from autopilot.commander.land_detector import LandDetector
from autopilot.commander.modes import FlightMode, mode_from_px4, mode_info
from autopilot.model.datatypes import NavState, Reference
from autopilot.model.geo import Home
from autopilot.navigation.setpoints import (
    MotionLimits,
    OffboardInput,
    OffboardSetpoint,
    PitchSetpoint,
    ReferenceShaper,
)
from autopilot.params.store import ParamStore

__all__ = ["Vehicle", "VehicleOutput", "VehicleEvent", "MissionSource", "FORCE_MAGIC"]

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming/disarming (PX4, ArduPilot).
FORCE_MAGIC = 21196
A = mavlink  # short alias for MAV_RESULT_* / MAV_LANDED_STATE_* / MAV_SEVERITY_*


class MissionSource(Protocol):
    """What the vehicle needs from ``autopilot.navigation.mission.MissionExecutor``."""

    def has_mission(self) -> bool: ...

    def start(self, now_us: int, nav: NavState | None) -> None: ...

    def update(self, now_us: int, nav: NavState | None): ...  # -> MissionStep


@dataclass(frozen=True)
class VehicleEvent:
    """A STATUSTEXT-worthy event; ``severity`` is a MAV_SEVERITY."""

    severity: int
    text: str

    def __str__(self) -> str:
        return self.text


@dataclass(slots=True)
class VehicleOutput:
    """One step's result. ``ref`` None means motors off/idle (disarmed, or armed on the ground)."""

    time_us: int
    armed: bool
    ref: Reference | None
    mode: FlightMode
    intended_mode: FlightMode  # last mode commanded by a user (CURRENT_MODE.intended_custom_mode)
    landed: bool
    landed_state: int  # MAV_LANDED_STATE
    events: tuple[VehicleEvent, ...]
    prearm_ok: bool
    prearm_failures: tuple[str, ...]
    failsafe_active: bool
    failsafes: tuple[str, ...]  # active failsafe conditions (autopilot.commander.failsafe.CONDITIONS)
    mission_step: object | None = None  # the MissionStep of this step in AUTO.MISSION


class Vehicle:
    """Modes, arming, landed detection and failsafes (module doc)."""

    def __init__(self, params: ParamStore, home: Home, mission: MissionSource | None = None):
        self.params, self.home, self.mission = params, home, mission
        self.mode = self.intended_mode = FlightMode.LOITER
        self.armed = False
        self._now_us: int | None = None
        self._nav: NavState | None = None
        self._est_ok = False
        self._sim_ok = False
        self._land = LandDetector(params)
        self._land_done_us: int | None = None
        self._touched_down = False  # the land detector fired while armed (a landing, any mode)
        self._idle_since_us: int | None = None
        self._events: list[VehicleEvent] = []
        self._fs = FailsafeMonitor(params)
        self._gcs_last_us: int | None = None
        self._shaper = ReferenceShaper(params)
        self._last_ref: Reference | None = None
        self._target: np.ndarray | None = None  # hold / takeoff / land / leg target, W
        self._target_psi: float | None = None
        self._speed: float | None = None  # reposition / mission speed override [m/s]
        self._takeoff_alt: float | None = None
        self._phase = ""  # RTL: climb | return | land; TAKEOFF: climb
        self._off = OffboardInput(int(params["COM_OF_QUEUE_MAX"]))
        self._mission_step = None
        self._mission_landing = False
        self.link_time_scale = 1.0  # see set_link_time_scale

    def set_link_time_scale(self, scale: float) -> None:
        """Vehicle seconds per wall second (the simulation speed factor, >= 1). The timeouts
        that wait on a ground station's wall clock -- GCS heartbeat loss, offboard stream loss
        and freshness, the pre-flight auto-disarm (the gap between a script's arm and takeoff)
        -- are multiplied by it, so a script behaves the same at any simulation speed."""
        self.link_time_scale = max(1.0, float(scale))

    @property
    def landed(self) -> bool:
        return self._land.landed

    @property
    def failsafe_active(self) -> bool:
        return self._fs.any_active

    @property
    def nav(self) -> NavState | None:
        """The latest NavState given to :meth:`step`."""
        return self._nav

    # --- events ---------------------------------------------------------------------------
    def _event(self, text: str, severity: int = A.MAV_SEVERITY_INFO) -> None:
        self._events.append(VehicleEvent(severity, text))

    # --- inputs from the services ---------------------------------------------------------
    def notify_gcs_heartbeat(self, now_us: int) -> None:
        """A ground-station HEARTBEAT arrived (arms the GCS-loss failsafe)."""
        if self._gcs_last_us is None:
            self._event("Ground station connected")
        self._gcs_last_us = now_us

    def offboard_setpoint(self, sp: OffboardSetpoint | PitchSetpoint, now_us: int) -> bool:
        """Queue a setpoint (applied at ``sp.time_us``, at once if not ahead). False if the
        queue is full (COM_OF_QUEUE_MAX) and the setpoint was dropped."""
        if not self._off.receive(sp, now_us):
            self._event("Offboard queue full, setpoint dropped", A.MAV_SEVERITY_WARNING)
            return False
        return True

    def awaiting_setpoints(self, now_us: int) -> bool:
        """True while a scheduled offboard stream has not yet covered ``now_us``.

        With setpoints that were being scheduled ahead of the vehicle clock (``time_boot_ms``
        in the future) but none yet for this step, in any mode, the shell holds the step
        briefly (bounded in wall time) so the ground station can catch up, and executes the
        commands it deferred to this point: a script's flight is then the same at any
        simulation speed and machine load (DESIGN §6.2).
        """
        until = self._off.scheduled_until_us
        return until is not None and until < now_us

    @property
    def offboard_scheduled_until_us(self) -> int | None:
        """The latest time a scheduled offboard position setpoint was queued for."""
        return self._off.scheduled_until_us

    # --- pre-arm --------------------------------------------------------------------------
    def prearm_failures(self) -> tuple[str, ...]:
        out = []
        if not self._est_ok or self._nav is None:
            out.append("estimator not converged")
        if not self._sim_ok:
            out.append("simulator link down")
        if not self._land.landed:
            out.append("not landed")
        mode = self.mode
        if mode is FlightMode.LAND or mode is FlightMode.RTL:
            out.append(f"cannot arm in {mode.name}")
        elif mode is FlightMode.OFFBOARD and not self._offboard_stream_ok():
            out.append("no offboard setpoint stream")
        elif mode is FlightMode.MISSION and not self._has_mission():
            out.append("no mission")
        return tuple(out) if out else ()

    def _has_mission(self) -> bool:
        return self.mission is not None and self.mission.has_mission()

    def _offboard_stream_ok(self) -> bool:
        return self._off.stream_ok(self._now_us, self.params["COM_OF_LOSS_T"] * self.link_time_scale)

    # --- commands (each returns a MAV_RESULT) -----------------------------------------------
    def arm(self, now_us: int, force: bool = False) -> int:
        if self.armed:
            return A.MAV_RESULT_ACCEPTED
        fails = self.prearm_failures()
        if fails and not force:
            self._event("Arming denied: " + ", ".join(fails), A.MAV_SEVERITY_CRITICAL)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = True
        self._touched_down = False
        self._idle_since_us = now_us
        self._land_done_us = None
        self._reset_reference()
        self._event("Armed" + (" (forced)" if force else ""))
        if self.mode is FlightMode.MISSION and self.mission is not None:
            self.mission.start(now_us, self._nav)
        if self.mode in (FlightMode.LOITER, FlightMode.POSCTL):
            self._target = None
        return A.MAV_RESULT_ACCEPTED

    def disarm(self, now_us: int, force: bool = False, reason: str = "") -> int:
        if not self.armed:
            return A.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            self._event("Disarming denied: not landed", A.MAV_SEVERITY_CRITICAL)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        self.armed = False
        self._reset_reference()
        self._off.scheduled_until_us = None  # a disarm ends a scheduled flight: the gate lets go
        self._event("Disarmed" + (f" ({reason})" if reason else ""))
        return A.MAV_RESULT_ACCEPTED

    def set_mode(self, main: int, sub: int) -> int:
        """DO_SET_MODE / SET_MODE with a PX4 (main, sub) pair."""
        mode = mode_from_px4(main, sub)
        if mode is None:
            return A.MAV_RESULT_DENIED
        return self.set_flight_mode(mode)

    def set_flight_mode(self, mode: FlightMode, user: bool = True) -> int:
        if mode is FlightMode.OFFBOARD and not self._offboard_stream_ok():
            self._event("Offboard denied: no setpoint stream", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        if mode is FlightMode.MISSION and not self._has_mission():
            self._event("Mission denied: no mission", A.MAV_SEVERITY_WARNING)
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
            self._event("Takeoff denied: already flying", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        self._takeoff_alt = float(alt_m)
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
            self._event("Reposition denied: not flying", A.MAV_SEVERITY_WARNING)
            return A.MAV_RESULT_TEMPORARILY_REJECTED
        if self.mode is not FlightMode.LOITER:
            self.intended_mode = FlightMode.LOITER
            self._enter(FlightMode.LOITER)
        base = self._target if self._target is not None else self._nav_pos()
        pos = np.asarray(pos_W, dtype=float)
        self._target = np.where(np.isnan(pos), base, pos)
        if not math.isnan(psi):
            self._target_psi = float(psi)
        self._speed = speed if speed is not None and speed > 0 else None
        return A.MAV_RESULT_ACCEPTED

    # --- mode entry -------------------------------------------------------------------------
    def _nav_pos(self) -> np.ndarray:
        if self._nav is not None:
            return np.array(self._nav.pos_W, dtype=float)
        return np.zeros(3)

    def _nav_psi(self) -> float:
        return float(self._nav.euler[2]) if self._nav is not None else 0.0

    def _enter(self, mode: FlightMode) -> None:
        prev = self.mode
        self.mode = mode
        self._phase, self._speed, self._land_done_us = "", None, None
        self._mission_landing = False
        self._target_psi = self._last_ref.psi if self._last_ref is not None else self._nav_psi()
        if mode in (FlightMode.LOITER, FlightMode.POSCTL):
            self._target = None if self.landed else self._nav_pos()
        elif mode is FlightMode.LAND:
            p = self._nav_pos()
            self._target = np.array([p[0], p[1], 0.0])
        elif mode is FlightMode.RTL:
            p = self._nav_pos()
            if self.landed:
                self._phase, self._target = "land", np.array([p[0], p[1], 0.0])
            else:
                self._phase = "climb"
                self._target = np.array([p[0], p[1], max(p[2], self.params["RTL_RETURN_ALT"])])
        elif mode is FlightMode.TAKEOFF:
            self._target, self._phase = None, "climb"
        elif mode is FlightMode.OFFBOARD:
            self._shaper.reset()  # leaving OFFBOARD re-seeds it from the offboard reference
            self._off.start(self._last_ref or self._hold_reference())
        elif mode is FlightMode.MISSION and self.armed and self.mission is not None:
            self.mission.start(self._now_us or 0, self._nav)
        if prev is FlightMode.OFFBOARD and mode is not FlightMode.OFFBOARD:
            self._off.stop()
        if mode is FlightMode.LAND or mode is FlightMode.RTL:
            # a landing ends a scheduled flight, as a disarm does: the clock is not held for
            # setpoints past it (a script's stream ends with its land command; a new stream
            # scheduled ahead starts a new schedule)
            self._off.scheduled_until_us = None
        self._event(f"Mode {mode_info(mode).name}")

    def _hold_reference(self) -> Reference:
        z3 = np.zeros(3)
        return Reference(pos_W=self._nav_pos(), vel_W=z3, acc_W=z3, psi=self._nav_psi())

    def _reset_reference(self) -> None:
        self._shaper.reset()
        self._last_ref = None
        self._off.stop()
        if self.mode is FlightMode.OFFBOARD:
            self._off.start(self._hold_reference())

    # --- the step ----------------------------------------------------------------------------
    def step(self, now_us: int, nav: NavState | None, estimator_ok: bool, sim_link_ok: bool) -> VehicleOutput:
        """Advance the state machine to ``now_us`` and produce this step's reference.

        A clock that goes back (the simulator restarted) re-initialises the vehicle: disarmed,
        offboard queue and timers cleared, mode kept."""
        if self._now_us is not None and now_us < self._now_us:
            self._restart_clock(now_us)
        dt = 0.0 if self._now_us is None else (now_us - self._now_us) * 1e-6
        self._now_us = now_us
        if nav is not None:
            self._nav = nav
        self._est_ok, self._sim_ok = bool(estimator_ok), bool(sim_link_ok)
        self._off.advance(now_us)
        self._update_landed(now_us)
        self._failsafes(now_us)
        ref = self._reference(now_us, dt) if self.armed else None
        self._auto_disarm(now_us, ref)
        if not self.armed:
            ref = None
        if ref is None:
            self._shaper.reset()  # idle: the next reference starts from the estimate at rest
        self._last_ref = ref
        if self._events:
            events, self._events = tuple(self._events), []
        else:
            events = ()
        fails = self.prearm_failures()
        active = self._fs.active_conditions
        mode = self.mode
        return VehicleOutput(
            now_us, self.armed, ref, mode, self.intended_mode, self._land.landed, self._landed_state(),
            events, not fails, fails, bool(active), active,
            self._mission_step if mode is FlightMode.MISSION else None)

    def _restart_clock(self, now_us: int) -> None:
        self._event("Vehicle clock went back (simulator restart): re-initialised", A.MAV_SEVERITY_WARNING)
        if self.armed:
            self.armed = False
            self._event("Disarmed (clock reset)")
        self._off.clear()
        self._land.reset()
        self._fs = FailsafeMonitor(self.params)
        if self._gcs_last_us is not None:
            self._gcs_last_us = now_us
        self._idle_since_us = self._land_done_us = None
        self._reset_reference()
        self._now_us = None

    def _update_landed(self, now_us: int) -> None:
        idle = self.armed and self._last_ref is None  # armed at ground idle the previous step
        if self._land.update(now_us, self._nav, idle=idle):
            self._event("Landing detected")
            self._touched_down = self.armed
        elif not self.landed:
            self._touched_down = False

    def _landed_state(self) -> int:
        """MAV_LANDED_STATE. A disarmed vehicle reports ON_GROUND whatever the detector says (PX4:
        "when not armed, consider to be landed"): an estimate drifting on the ground after the
        disarm must not show a parked vehicle in the air. The detector itself keeps the
        estimate's view, for the pre-arm check and a vehicle disarmed in the air."""
        if not self.armed:
            return A.MAV_LANDED_STATE_ON_GROUND
        if self.mode is FlightMode.TAKEOFF and self._phase == "climb":
            return A.MAV_LANDED_STATE_TAKEOFF
        landed = self._land.landed
        if not landed and self._landing():
            return A.MAV_LANDED_STATE_LANDING
        return A.MAV_LANDED_STATE_ON_GROUND if landed else A.MAV_LANDED_STATE_IN_AIR

    def _landing(self) -> bool:
        if self.mode is FlightMode.LAND or (self.mode is FlightMode.RTL and self._phase == "land"):
            return True
        return self.mode is FlightMode.MISSION and self._mission_landing

    def _failsafes(self, now_us: int) -> None:
        pos = None if self._nav is None else self._nav.pos_W
        triggers = self._fs.check(now_us, self._gcs_last_us, self.mode is FlightMode.OFFBOARD,
                                  self._off.last_us, self._sim_ok, self._est_ok, pos, self.link_time_scale)
        for i, t in enumerate(triggers):
            act = t.action if self.armed else FailsafeAction.NONE
            self._event(f"Failsafe: {t.text} - {act.name.lower()}", A.MAV_SEVERITY_CRITICAL)
            if i > 0 or act is FailsafeAction.NONE:
                continue  # one action per step: the most severe
            if act is FailsafeAction.DISARM or self.landed:
                self.disarm(now_us, force=True, reason="failsafe")
            else:
                mode = {FailsafeAction.HOLD: FlightMode.LOITER, FailsafeAction.RTL: FlightMode.RTL,
                        FailsafeAction.LAND: FlightMode.LAND}[act]
                if mode is not self.mode or mode is FlightMode.LOITER:  # a hold re-captures
                    self._enter(mode)

    def _auto_disarm(self, now_us: int, ref: Reference | None) -> None:
        if not self.armed:
            return
        p = self.params
        if self.landed and (self._landing() or self._touched_down):  # PX4: disarm after any landing
            if self._land_done_us is None:
                self._land_done_us = now_us
                self._event("Landed")
            if now_us - self._land_done_us >= p["COM_DISARM_LAND"] * 1e6:
                self.disarm(now_us, reason="landed")
            return
        if self.landed and ref is None and p["COM_DISARM_PRFLT"] > 0:
            if self._idle_since_us is None:
                self._idle_since_us = now_us
            if now_us - self._idle_since_us >= p["COM_DISARM_PRFLT"] * self.link_time_scale * 1e6:
                self.disarm(now_us, reason="no takeoff")
        else:
            self._idle_since_us = None

    # --- reference generation ------------------------------------------------------------------
    def _profile_ref(self, target, dt: float, lim: MotionLimits, psi: float | None) -> Reference:
        self._shaper.seed(self._last_ref, self._nav_pos(), self._nav_psi())
        if psi is not None:
            self._target_psi = psi
        return self._shaper.step(target, self._target_psi, dt, lim)

    def _reference(self, now_us: int, dt: float) -> Reference | None:
        p = self.params
        if self.mode is FlightMode.OFFBOARD:
            if self._off.tracker is None:
                self._off.start(self._last_ref or self._hold_reference())
            return self._off.tracker.reference(now_us)
        if self.mode in (FlightMode.LOITER, FlightMode.POSCTL):
            if self.landed:  # holding on the ground: idle (a flying hold is never "landed")
                self._target = None
                return None
            if self._target is None:
                self._target = self._nav_pos()
            return self._profile_ref(self._target, dt, MotionLimits.from_params(p, v_xy=self._speed), None)
        if self.mode is FlightMode.TAKEOFF:
            if self._target is None:
                p0 = self._nav_pos()
                alt = self._takeoff_alt if self._takeoff_alt is not None else p["MIS_TAKEOFF_ALT"]
                self._target = np.array([p0[0], p0[1], p0[2] + alt])
                self._event(f"Takeoff to {alt:.1f} m")
            tko = MotionLimits.from_params(p, v_up=p["MPC_TKO_SPEED"])
            ref = self._profile_ref(self._target, dt, tko, None)
            if (self._nav is not None and abs(self._nav.pos_W[2] - self._target[2]) < p["NAV_ACC_RAD"]
                    and self._shaper.distance(self._target) < p["NAV_ACC_RAD"]):
                target = self._target
                self._enter(FlightMode.LOITER)
                self.intended_mode = FlightMode.LOITER
                self._target = target
            return ref
        if self.mode is FlightMode.LAND:
            return self._land_ref(dt)
        if self.mode is FlightMode.RTL:
            return self._rtl_ref(dt, MotionLimits.from_params(p, v_xy=self._speed))
        if self.mode is FlightMode.MISSION:
            return self._mission_ref(now_us, dt)
        return None

    def _land_ref(self, dt: float) -> Reference | None:
        if self.landed:
            return None
        lim = MotionLimits.from_params(self.params, v_down=self.params["MPC_LAND_SPEED"])
        return self._profile_ref(self._target, dt, lim, None)

    def _rtl_ref(self, dt: float, lim: MotionLimits) -> Reference | None:
        p = self.params
        if self._phase == "land":
            return self._land_ref(dt)
        ref = self._profile_ref(self._target, dt, lim, None)
        if self._shaper.distance(self._target) < p["NAV_ACC_RAD"]:
            if self._phase == "climb":
                self._phase = "return"
                self._target = np.array([0.0, 0.0, self._target[2]])
            elif self._phase == "return":
                self._phase = "land"
                self._target = np.array([0.0, 0.0, 0.0])
        return ref

    def _mission_ref(self, now_us: int, dt: float) -> Reference | None:
        """AUTO.MISSION: follow the executor's MissionStep. A mission that ends with a landing
        stays in AUTO.MISSION until the landed detector confirms and auto-disarm follows;
        otherwise 'done' switches to AUTO.LOITER (PX4 behaviour)."""
        p = self.params
        if self.mission is None:
            return None
        step = self.mission.update(now_us, self._nav)
        self._mission_step = step
        if step.action == "done" and not self._mission_landing:
            self.intended_mode = FlightMode.LOITER
            self._enter(FlightMode.LOITER)
            self._event("Mission finished")
            return self._reference(now_us, dt)
        self._mission_landing = step.action in ("land", "done")
        if self._mission_landing:
            if self.landed:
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
