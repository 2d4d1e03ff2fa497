"""The commander: modes, arming, landed detection, failsafes, auto-disarm (design.md §6.2, §8).

Pure: no sockets, no clocks. The process shell calls :meth:`Vehicle.step` once per vehicle
step (100 Hz, the HIL_SENSOR clock) and hands :attr:`VehicleOutput.ref` to the flight core;
the MAVLink services call the command methods (:mod:`autopilot.commander.commands`), which
answer with a MAV_RESULT. Everything is in the paper's W frame (x north, y west, z up) about
the home point, which is the W origin; the ground is the plane z = 0 (home altitude). Headings
are paper ψ = −yaw_NED.

Modes are PX4's (:mod:`autopilot.commander.modes`); what each one flies is the navigator's
(:mod:`autopilot.navigation.navigator`). Armed on the ground in a hold mode the reference is
None (motors idle); the auto-disarm and pre-arm rules are :mod:`autopilot.commander.arming`.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.arming import AutoDisarm, prearm_failures
from autopilot.commander.commands import Commands
from autopilot.commander.failsafe import FAILSAFE_MODES, FailsafeAction, FailsafeMonitor
from autopilot.commander.land_detector import LandDetector, landed_state
from autopilot.commander.modes import FlightMode, mode_info
from autopilot.commander.status import VehicleEvent, VehicleOutput
from autopilot.model.datatypes import NavState, Reference
from autopilot.model.geo import Home
from autopilot.navigation.navigator import MissionSource, Navigator
from autopilot.navigation.setpoints import OffboardSetpoint, PitchSetpoint
from autopilot.params.store import ParamStore

__all__ = ["Vehicle", "FORCE_MAGIC"]

#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming/disarming (PX4, ArduPilot).
FORCE_MAGIC = 21196
A = mavlink  # short alias for MAV_RESULT_* / MAV_LANDED_STATE_* / MAV_SEVERITY_*


class Vehicle(Commands):
    """The commander: modes, arming, landed detection and failsafes (module doc); the reference
    of each mode comes from its :class:`~autopilot.navigation.navigator.Navigator`; the command
    methods (arm, disarm, set_mode, takeoff, land, rtl, reposition) from
    :class:`~autopilot.commander.commands.Commands`."""

    def __init__(self, params: ParamStore, home: Home, mission: MissionSource | None = None):
        self.params, self.home = params, home
        self.mode = self.intended_mode = FlightMode.LOITER
        self.armed = False
        self._now_us: int | None = None
        self._nav: NavState | None = None
        self._est_ok = False
        self._sim_ok = False
        self._ctl_ok = True
        self._act_ok = True
        self._est_usable = True
        self._land = LandDetector(params)
        self._disarm = AutoDisarm(params)
        self._events: list[VehicleEvent] = []
        self._fs = FailsafeMonitor(params)
        self._gcs_last_us: int | None = None
        self.navigator = Navigator(params, self, mission)
        self._off = self.navigator.offboard  # the offboard setpoint input (queue, stream timing)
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
    def failsafes(self) -> tuple[str, ...]:
        """The failsafe conditions now active (:data:`autopilot.commander.failsafe.CONDITIONS`)."""
        return self._fs.active_conditions

    @property
    def nav(self) -> NavState | None:
        """The latest NavState given to :meth:`step`."""
        return self._nav

    def event(self, text: str, severity: int = A.MAV_SEVERITY_INFO) -> None:
        """Report ``text`` in this step's :attr:`VehicleOutput.events`."""
        self._events.append(VehicleEvent(severity, text))

    # --- inputs from the services ---------------------------------------------------------
    def notify_gcs_heartbeat(self, now_us: int) -> None:
        """A ground-station HEARTBEAT arrived (arms the GCS-loss failsafe)."""
        if self._gcs_last_us is None:
            self.event("Ground station connected")
        self._gcs_last_us = now_us

    def offboard_setpoint(self, sp: OffboardSetpoint | PitchSetpoint, now_us: int) -> bool:
        """Queue a setpoint (applied at ``sp.time_us``, at once if not ahead). False if the
        queue is full (COM_OF_QUEUE_MAX) and the setpoint was dropped."""
        if not self._off.receive(sp, now_us):
            self.event("Offboard queue full, setpoint dropped", A.MAV_SEVERITY_WARNING)
            return False
        return True

    def awaiting_setpoints(self, now_us: int) -> bool:
        """True while a scheduled offboard stream (setpoints ahead of the vehicle clock) has not
        yet covered ``now_us``, in any mode: the shell then holds the step briefly so the ground
        station can catch up, and a script flies the same at any speed and load (design.md §6.2)."""
        until = self._off.scheduled_until_us
        return until is not None and until < now_us

    @property
    def offboard_scheduled_until_us(self) -> int | None:
        """The latest time a scheduled offboard position setpoint was queued for."""
        return self._off.scheduled_until_us

    def sim_link_lost(self) -> tuple[VehicleEvent, ...]:
        """The shell's wall-clock supervision found the simulator link lost: no sensor frame,
        so no step, will come to run the failsafe (design.md §6.2, §6.3). The failsafes run now,
        at the last vehicle time, with the link down, and COM_SIM_LOSS_ACT is applied at once:
        disarm = motors off now; hold / RTL / land = that mode is entered now and flown from the
        next sensor frame (with no sensor data nothing can be flown: in HIL the motors are the
        plant's, which is what was lost); none = the warning only. A loss is an edge: once per
        loss, re-armed by a step with the link up. Returns the events (the shell reports them,
        there is no step output to carry them)."""
        if self._now_us is None or not self._sim_ok:
            return ()
        self._sim_ok = False
        self._failsafes(self._now_us)
        return self.drain_events()

    def drain_events(self) -> tuple[VehicleEvent, ...]:
        """The events reported since the last step (or drain), cleared."""
        if not self._events:
            return ()
        events, self._events = tuple(self._events), []
        return events

    # --- pre-arm --------------------------------------------------------------------------
    def prearm_failures(self) -> tuple[str, ...]:
        return prearm_failures(self._est_ok and self._nav is not None, self._sim_ok, self._land.landed,
                               self.mode, self._offboard_stream_ok, self._has_mission)

    def _has_mission(self) -> bool:
        mission = self.navigator.mission
        return mission is not None and mission.has_mission()

    def _offboard_stream_ok(self) -> bool:
        return self._off.stream_ok(self._now_us, self.params["COM_OF_LOSS_T"] * self.link_time_scale)

    # --- mode entry -------------------------------------------------------------------------
    def switch_mode(self, mode: FlightMode) -> None:
        """A mode change of the navigator's (takeoff reached, mission done): the intended mode follows."""
        self.intended_mode = mode
        self._enter(mode)

    def _enter(self, mode: FlightMode) -> None:
        prev = self.mode
        self.mode = mode
        self._disarm.land_done_us = None
        self.navigator.enter(mode, prev, self._now_us)
        self.event(f"Mode {mode_info(mode).name}")

    # --- the step ----------------------------------------------------------------------------
    def step(self, now_us: int, nav: NavState | None, estimator_ok: bool, sim_link_ok: bool,
             controller_ok: bool = True, estimate_usable: bool = True,
             actuator_ok: bool = True, actuator_terminal: bool = False) -> VehicleOutput:
        """Advance the state machine to ``now_us`` and produce this step's reference.

        ``controller_ok``: the flight core produced its command (last step); ``estimate_usable``:
        the estimate can still be flown on (:attr:`autopilot.core.FlightCore.estimate_usable`;
        with COM_EKF_TERM an estimator failure then terminates, design.md §5.2);
        ``actuator_ok``: no failed actuator the path needs; ``actuator_terminal``: a rotor
        is dead (with COM_ACT_TERM the actuator failsafe then terminates, design.md §5.4).

        A clock that goes back (the simulator restarted) re-initialises the vehicle: disarmed,
        offboard queue and timers cleared, mode kept."""
        if self._now_us is not None and now_us < self._now_us:
            self._restart_clock(now_us)
        dt = 0.0 if self._now_us is None else (now_us - self._now_us) * 1e-6
        self._now_us = now_us
        if nav is not None:
            self._nav = nav
        self._est_ok, self._sim_ok = bool(estimator_ok), bool(sim_link_ok)
        self._ctl_ok, self._est_usable = bool(controller_ok), bool(estimate_usable)
        self._act_ok, self._act_term = bool(actuator_ok), bool(actuator_terminal)
        self._off.advance(now_us)
        self._update_landed(now_us)
        self._failsafes(now_us)
        ref = self.navigator.reference(now_us, dt) if self.armed else None
        self._auto_disarm(now_us, ref)
        if not self.armed:
            ref = None
        self.navigator.settle(ref)
        events = self.drain_events()
        fails = self.prearm_failures()
        active = self._fs.active_conditions
        mode, landed, nv = self.mode, self._land.landed, self.navigator
        state = landed_state(self.armed, landed, mode is FlightMode.TAKEOFF and nv.phase == "climb",
                             not landed and self._landing())
        return VehicleOutput(now_us, self.armed, ref, mode, self.intended_mode, landed, state, events,
                             not fails, fails, bool(active), active,
                             nv.mission_step if mode is FlightMode.MISSION else None)

    def _restart_clock(self, now_us: int) -> None:
        self.event("Vehicle clock went back (simulator restart): re-initialised", A.MAV_SEVERITY_WARNING)
        if self.armed:
            self.armed = False
            self.event("Disarmed (clock reset)")
        self._off.clear()
        self._land.reset()
        self._fs = FailsafeMonitor(self.params)
        if self._gcs_last_us is not None:
            self._gcs_last_us = now_us
        self._disarm.reset()
        self.navigator.reset()
        self._now_us = None

    def _update_landed(self, now_us: int) -> None:
        idle = self.armed and self.navigator.last_ref is None  # armed at ground idle the previous step
        if self._land.update(now_us, self._nav, idle=idle):
            self.event("Landing detected")
            self._disarm.touched_down = self.armed
        elif not self.landed:
            self._disarm.touched_down = False

    def _landing(self) -> bool:
        if self.mode is FlightMode.LAND or (self.mode is FlightMode.RTL and self.navigator.phase == "land"):
            return True
        return self.mode is FlightMode.MISSION and self.navigator.mission_landing

    def _failsafes(self, now_us: int) -> None:
        pos = None if self._nav is None else self._nav.pos_W
        triggers = self._fs.check(now_us, self._gcs_last_us, self.mode is FlightMode.OFFBOARD,
                                  self._off.last_us, self._sim_ok, self._est_ok, pos, self.link_time_scale,
                                  self._ctl_ok, self._act_ok)
        terminate = (self.armed and not self._est_usable and self._fs.active["estimator_failure"]
                     and int(self.params["COM_EKF_TERM"]) == 1)
        for i, t in enumerate(triggers):
            act = t.action if self.armed else FailsafeAction.NONE
            self.event(f"Failsafe: {t.text} - {act.name.lower()}", A.MAV_SEVERITY_CRITICAL)
            if i > 0 or act is FailsafeAction.NONE:
                continue  # one action per step: the most severe
            if act is FailsafeAction.DISARM or self.landed:
                self.disarm(now_us, force=True, reason="failsafe")
            else:
                mode = FAILSAFE_MODES[act]
                if mode is not self.mode or mode is FlightMode.LOITER:  # a hold re-captures
                    self._enter(mode)
        if terminate and self.armed:
            # the estimator failsafe cannot land on an estimate that has no attitude (or with a
            # controller that makes no command): flight termination (design.md §5.2)
            self.event("Failsafe: estimate unusable - terminate", A.MAV_SEVERITY_EMERGENCY)
            self.disarm(now_us, force=True, reason="flight termination")
        elif (self.armed and self._act_term and self._fs.active["actuator_failure"]
              and int(self.params["COM_ACT_TERM"]) == 1):
            # a dead rotor: a landing on what remains tips over or drifts away (design.md §5.4)
            self.event("Failsafe: rotor lost - terminate", A.MAV_SEVERITY_EMERGENCY)
            self.disarm(now_us, force=True, reason="flight termination")

    def _auto_disarm(self, now_us: int, ref: Reference | None) -> None:
        if self.armed:
            landed = self.landed
            reason = self._disarm.check(now_us, landed, landed and self._landing(), ref is None,
                                        self.link_time_scale, self.event)
            if reason:
                self.disarm(now_us, reason=reason)
