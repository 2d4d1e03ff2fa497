"""The autopilot process's loop: select on the sockets, one lockstep vehicle step per new
HIL_SENSOR (design.md §6, §6.1), the ground-station messages in and out, the simulator
link supervised on the wall clock (design.md §6.3).

One loop, driven by the plant: every *new* HIL_SENSOR is one vehicle step::

    frame -> FlightCore.estimate -> Vehicle.step (mode, reference, failsafes)
          -> FlightCore.control -> HIL_ACTUATOR_CONTROLS        (sent first: the plant waits on it)
          -> telemetry snapshot, vehicle-time services tick -> ground stations
          -> FlightCore.advance_ahead (the next step's delayed-filter work, the same result)

The vehicle clock is HIL_SENSOR ``time_usec``; vehicle-time services (heartbeat, telemetry
streams, commands, offboard, failsafes) tick on it. Services whose timeouts guard a
ground-station *transfer* over a wall-clock link (parameter streaming, the mission transfer
protocol) tick on the wall clock instead, every loop iteration, so a parameter download or a
mission upload works at any simulation speed and while the plant is absent. Before the plant
appears and after it is lost, HEARTBEAT goes out at 1 Hz wall so ground stations still see
the vehicle; a lost link runs its failsafe at once, on the wall clock (COM_SIM_LOSS_ACT;
HEARTBEAT and SYS_STATUS at once, then at 1 Hz). A step the ground station's scheduled
offboard stream has not yet covered is held briefly (:mod:`autopilot.mavlink.schedule_gate`).

:class:`Lockstep` is the loop; :class:`autopilot.app.Autopilot` derives from it and wires the
parts it runs (the attributes listed in the class doc).
"""

from __future__ import annotations

import select
import sys
import time

from autopilot.commander.modes import FlightMode
from autopilot.mavlink.heartbeat import statustext
from autopilot.mavlink.service import mavlink
from autopilot.model.datatypes import ActuatorCommand, ActuatorState, SensorFrame

__all__ = ["Lockstep", "AWAIT_SETPOINT_S", "HOLD_HEARTBEAT_S"]

#: Longest a step is held waiting for a scheduled offboard setpoint [s wall] (the plant
#: re-sends after 0.5 s and gives the autopilot up after 10 s; a loaded 2-core machine can
#: keep a ground-station script off the CPU for over a second).
AWAIT_SETPOINT_S = 3.0
#: HEARTBEAT period while a step is held for the ground station [s wall].
HOLD_HEARTBEAT_S = 0.2
#: Size past which the reply routes (sender -> link) are pruned to the links' peer tables.
_PEER_LINK_MAX = 256
#: The offboard setpoint messages, routed straight to the offboard service.
_OFFBOARD_IDS = frozenset({mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                           mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET})


def _us(t_s: float) -> int:
    return int(t_s * 1e6)


class Lockstep:
    """The select loop and the lockstep step (module doc).

    The wiring provides: ``core`` (FlightCore), ``vehicle``, ``sim`` (SimLink), ``links`` (the
    GcsLinks), ``outbox``, ``gate`` (ScheduleGate), the services ``heartbeat``, ``offboard``,
    ``mission_service``, ``telemetry``, the lists ``vehicle_services`` and ``wall_services``,
    and ``snapshots`` (the telemetry SnapshotBuilder)."""

    def __init__(self):
        self._peer_link: dict = {}
        self._now_us = 0
        self._stepped = False
        self._sim_lost_reported = False
        self._next_wall_hb = 0.0
        self.steps = 0
        self.step_wall_s = 0.0
        self._est_ok_reported: bool | None = None  # the estimator health last seen (None: no step yet)
        self._est_seen_ok = False  # healthy once: from then on, changes are reported
        self._act_source_reported: str | None = None  # the INDI actuator feedback last reported
        self._horizon_reported: float | None = None  # the fusion horizon last reported [s]
        self._stale_reported = False  # a fix older than the horizon reported
        self._ctl_was_ok = True       # the flight core's controller_ok last seen
        self._faults_reported = 0
        #: What the first ground station to speak is told once (STATUSTEXT): e.g. the values
        #: file's refused entries, replaced by their defaults at start.
        self.boot_warnings: list[str] = []
        #: Inbound messages whose handler raised: caught at the service boundary, counted by
        #: message type, reported once per type (stderr and STATUSTEXT); the loop goes on.
        self.handler_errors: dict[str, int] = {}
        #: The flight logger (autopilot.flightlog.logger.FlightLogger) or None: it sees each step
        #: after its answer and its telemetry are out, and the STATUSTEXTs sent (design.md §6.4).
        self.flight_log = None

    # --- messages out --------------------------------------------------------------------------
    def _flush(self) -> None:
        """Pack what the services produced (each link its own sequence numbers; links whose frame
        would be identical share one packing) and send it, one batch per destination."""
        items = self.outbox.drain()
        if not items:
            return
        if self.flight_log is not None:
            self.flight_log.outgoing(items)  # STATUSTEXTs into the flight log
        links = self.links
        for peer, msg in items:
            if peer is None:
                shared: dict = {}
                for link in links:
                    link.queue(link.encode(msg, shared))
            else:
                link = self._peer_link.get(peer)
                if link is not None:
                    link.queue(link.encode(msg), peer)
        for link in links:
            link.flush()

    def _statustext(self, text: str, severity: int) -> None:
        for m in statustext(text, severity):
            self.outbox.send(m)

    # --- messages in ---------------------------------------------------------------------------
    def _receive_gcs(self) -> None:
        wall_us = _us(time.monotonic())
        for link in self.links:
            for msg, peer in link.receive():  # at most RX_BUDGET datagrams per link (design.md §6.3)
                self._peer_link[peer] = link
                if self.boot_warnings:
                    warnings, self.boot_warnings = self.boot_warnings, []
                    for text in warnings:
                        self._statustext(text, mavlink.MAV_SEVERITY_WARNING)
                if self.gate.defer(msg, peer, self._now_us):
                    continue
                self._dispatch(msg, peer, wall_us)
        if len(self._peer_link) > _PEER_LINK_MAX:  # the senders the links still know, bounded as they are
            self._peer_link = {p: lk for p, lk in self._peer_link.items() if p in lk.peers}

    def _dispatch(self, msg, peer, wall_us: int) -> None:
        """Hand ``msg`` to the service that takes it. A handler that raises is a bug the
        message boundary did not stop: it is counted and reported, and no packet may take the
        process down (design.md §6.3)."""
        try:
            self._dispatch_to_services(msg, peer, wall_us)
        except Exception as exc:  # noqa: BLE001 - the service boundary: nothing escapes
            kind = msg.get_type()
            n = self.handler_errors.get(kind, 0) + 1
            self.handler_errors[kind] = n
            if n == 1:
                print(f"navig8-autopilot: handler error on {kind} from {peer}: {exc!r} ({msg})",
                      file=sys.stderr, flush=True)
                self._statustext(f"Internal error handling {kind}: ignored", mavlink.MAV_SEVERITY_ERROR)

    def _dispatch_to_services(self, msg, peer, wall_us: int) -> None:
        if msg.get_msgId() in _OFFBOARD_IDS:
            # the bulk of a script's traffic: of all the services only offboard consumes these
            # (the others return False for them, untouched; tests/unit/test_perf_fast_paths.py)
            self.offboard.handle(msg, peer, self._now_us)
            return
        for svc in self.wall_services:
            if svc.handle(msg, peer, wall_us):
                return
        for svc in self.vehicle_services:
            if svc.handle(msg, peer, self._now_us):
                return

    def _run_deferred(self, t_us: int) -> None:
        """Execute the commands the gate deferred, once step ``t_us`` lies past the schedule;
        announce the result at once with a HEARTBEAT (arming state, mode): the vehicle clock,
        which paces the heartbeat stream, is held here."""
        items = self.gate.due(t_us)
        if items:
            wall_us = _us(time.monotonic())
            for msg, peer in items:
                self._dispatch(msg, peer, wall_us)
            self.outbox.send(self.heartbeat.heartbeat())

    # --- one vehicle step ------------------------------------------------------------------------
    def _step(self, frame: SensorFrame, restarted: bool) -> None:
        c0 = time.perf_counter()
        if restarted:
            self._statustext(
                "Simulator restarted: estimator and vehicle re-initialised", mavlink.MAV_SEVERITY_WARNING
            )
            self.core.reset(
                ActuatorCommand(0, 0.0, 0.0, 0.0, 0.0, 0.0, False), ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0)
            )
        self._now_us = now = frame.time_us
        nav = self.core.estimate(frame)
        est_ok = self.core.estimator_ok
        if est_ok != self._est_ok_reported:
            self._report_estimator(est_ok)
        # a frame arrived: the link is up (its loss is supervised on the wall clock, poll_once)
        core = self.core
        if core.aligned and core.feedback == "ekf":
            self._report_fusion(core.status())
        if core.controller_ok != self._ctl_was_ok:
            self._report_control()
        vout = self.vehicle.step(now, nav, est_ok, True, core.controller_ok, core.estimate_usable,
                                 core.actuator_ok, core.actuator_terminal)
        out = self.core.control(frame, nav, vout.ref, vout.armed)
        self.sim.send_actuators(out.cmd)
        for fault in self.core.new_faults:  # each detected failure once (design.md §5.3, §5.4)
            self._statustext(fault.text, mavlink.MAV_SEVERITY_CRITICAL)
        if self.core.act_source != self._act_source_reported and out.control is not None:
            self._report_actuator_feedback(self.core.act_source)
        # --- ground-station side, after the plant has its answer ---
        self.mission_service.mission_mode = 1 if vout.mode is FlightMode.MISSION else 2
        if vout.mission_step is not None:
            for seq in vout.mission_step.reached:
                self.mission_service.item_reached(seq)
        self.telemetry.update_lazy(self.snapshots.builder(frame, nav, vout, est_ok, out), vout)
        for svc in self.vehicle_services:
            svc.tick(now)
        self._flush()  # while the plant computes the next step, not before this autopilot answers it
        if self.flight_log is not None:  # never raises; reads the step's estimator status
            core = self.core
            self.flight_log.step(frame, nav, vout, out,
                                 core.status() if core.aligned and core.feedback != "truth" else None)
        self.core.advance_ahead()  # the next step's delayed-filter work, while the plant computes
        self.steps += 1
        self.step_wall_s += time.perf_counter() - c0

    def _report_actuator_feedback(self, source: str | None) -> None:
        """STATUSTEXT when NI_ACT_FB = 1 loses its measurement (INDI falls back to the actuator
        model) and when it comes back (design.md §4.2)."""
        was, self._act_source_reported = self._act_source_reported, source
        if source == "fallback":
            self._statustext("Actuator feedback stale: INDI on the actuator model",
                             mavlink.MAV_SEVERITY_WARNING)
        elif source == "measured" and was == "fallback":
            self._statustext("Actuator feedback back: INDI on the measured actuators",
                             mavlink.MAV_SEVERITY_INFO)

    def _report_estimator(self, ok: bool) -> None:
        """STATUSTEXT on each estimator health change after it was first healthy, with the
        EKF's reason (the failsafe's own text says only that the estimator failed)."""
        was = self._est_ok_reported
        self._est_ok_reported = ok
        if was is None or not self._est_seen_ok:
            self._est_seen_ok = ok
            return
        if ok:
            self._statustext("Estimator healthy again", mavlink.MAV_SEVERITY_INFO)
            return
        why = self.core.failure_reason or "unhealthy"
        self._statustext(f"Estimator unhealthy: {why}", mavlink.MAV_SEVERITY_WARNING)

    def _report_fusion(self, st) -> None:
        """STATUSTEXT when the EKF's fusion horizon grows to a measured delay, and once when a fix
        older than the horizon is dropped (design.md §5.1): never a silent starvation."""
        if self._horizon_reported is None:
            self._horizon_reported = st.horizon_s
        elif st.horizon_s > self._horizon_reported:
            self._horizon_reported = st.horizon_s
            self._statustext(f"EKF horizon grown to {st.horizon_s * 1e3:.0f} ms (sensor delay)",
                             mavlink.MAV_SEVERITY_INFO)
        if st.fix_stale and not self._stale_reported and st.starved_fix:
            self._stale_reported = True
            self._statustext(f"EKF: {st.fix_stale} fixes older than {st.horizon_s * 1e3:.0f} ms horizon",
                             mavlink.MAV_SEVERITY_CRITICAL)
        if st.faults != self._faults_reported:
            first = self._faults_reported == 0
            self._faults_reported = st.faults
            if first:
                self._statustext(f"Estimator fault caught: {self.core.ekf.health().fault}"[:200],
                                 mavlink.MAV_SEVERITY_CRITICAL)

    def _report_control(self) -> None:
        """STATUSTEXT when the flight core's controller starts failing (its command held: an
        exception or a non-finite command; or the failure detector tripped, design.md §5.2), and
        when it is back while armed."""
        core = self.core
        self._ctl_was_ok = core.controller_ok
        if not core.controller_ok:
            why = core.tracking or "command held" + (f" ({core.control_fault})" if core.control_fault else "")
            self._statustext(f"Controller failing: {why}"[:200], mavlink.MAV_SEVERITY_CRITICAL)
        elif self.vehicle.armed:
            self._statustext("Controller ok again", mavlink.MAV_SEVERITY_INFO)

    # --- the loop ------------------------------------------------------------------------------
    def poll_once(self, timeout_s: float = 0.02) -> None:
        """Wait for any input up to ``timeout_s``, then do all the work it brings: the
        ground-station datagrams waiting, then at most one new vehicle step. One step per
        iteration keeps the ground stations' latency one step, whatever the simulation's pace:
        a plant that answers as fast as the autopilot (``--speed max``) always has the next
        sample ready, and draining the simulator link until it is empty never came back to the
        ground-station sockets (design.md §6.3)."""
        sim_fd = self.sim.fileno()
        rlist = [sim_fd] + [link.fileno() for link in self.links]
        try:
            ready, _, _ = select.select(rlist, [], [], 0.0 if self.sim.pending else timeout_s)
        except InterruptedError:
            ready = []
        if any(fd != sim_fd for fd in ready):
            self._receive_gcs()
        wall = time.monotonic()
        self.sim.heartbeat(wall)
        if self.sim.pending or sim_fd in ready:
            while True:
                step = self.sim.poll(0.0)
                if step is None:
                    break
                if step.is_new:
                    self._await_setpoints(step.frame.time_us)
                    if self._sim_lost_reported:
                        self._sim_lost_reported = False
                        self.telemetry.sim_link_ok = True
                        self._statustext("Simulator link back", mavlink.MAV_SEVERITY_INFO)
                    self._step(step.frame, step.plant_restarted)
                    self._stepped = True
                    break  # the next step after the ground stations have been read
        if self.sim.link_lost(wall) and self._stepped and not self._sim_lost_reported:
            self._sim_link_lost(wall)
        wall_us = _us(wall)
        for svc in self.wall_services:
            svc.tick(wall_us)
        if (not self._stepped or self._sim_lost_reported) and wall >= self._next_wall_hb:
            self._next_wall_hb = wall + 1.0
            self._wall_status()
        self._flush()

    def _sim_link_lost(self, wall: float) -> None:
        """The simulator link is lost (no sensor frame for the link timeout, wall clock): the
        failsafe runs here, not in a step, since no frame will come to run one (design.md §6.3).
        COM_SIM_LOSS_ACT is applied at once (:meth:`Vehicle.sim_link_lost`); HEARTBEAT (arming,
        mode, system_status) and SYS_STATUS (sensors unhealthy) say so at once, then at 1 Hz."""
        self._sim_lost_reported = True
        self._statustext("Simulator link lost: no sensor data", mavlink.MAV_SEVERITY_CRITICAL)
        self.telemetry.sim_link_ok = False
        self.telemetry.report(self.vehicle.sim_link_lost())
        self._next_wall_hb = wall + 1.0
        self._wall_status()

    def _wall_status(self) -> None:
        """HEARTBEAT, and SYS_STATUS once a step was seen, while no step paces the streams."""
        self.outbox.send(self.heartbeat.heartbeat())
        if self._sim_lost_reported:
            for m in self.telemetry.sys_status():
                self.outbox.send(m)

    def _await_setpoints(self, t_us: int) -> None:
        """Before stepping ``t_us``: run the deferred commands that are due, and hold the step
        (at most AWAIT_SETPOINT_S wall, less after holds that ran out) while a scheduled
        offboard stream has not covered it (autopilot.mavlink.schedule_gate)."""
        self._run_deferred(t_us)
        if self.gate.holding(t_us):
            start = time.monotonic()
            deadline = start + self.gate.hold_limit_s(start, AWAIT_SETPOINT_S)
            fds = [link.fileno() for link in self.links]
            next_hb = time.monotonic() + HOLD_HEARTBEAT_S
            while self.gate.holding(t_us):
                now = time.monotonic()
                left = deadline - now
                if left <= 0:
                    self.gate.give_up(now)
                    break
                ready, _, _ = select.select(fds, [], [], min(left, 0.01))
                if ready:
                    self._receive_gcs()
                    self._run_deferred(t_us)
                # parameter and mission transfers run on the wall clock: a held step does not
                # hold them (a hostile schedule must not leave a ground station unanswered)
                wall_us = _us(now)
                for svc in self.wall_services:
                    svc.tick(wall_us)
                if now >= next_hb:  # ground stations see the state while the clock is held
                    next_hb = now + HOLD_HEARTBEAT_S
                    self.outbox.send(self.heartbeat.heartbeat())
                self.sim.heartbeat(now)
                self.sim.hold_alive(now)
                self._flush()
            self._run_deferred(t_us)
        self._flush()

    def run(self, stop=lambda: False) -> None:
        while not stop():
            self.poll_once()
