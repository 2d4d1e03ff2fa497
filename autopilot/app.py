"""The autopilot process: the flight core, the vehicle and the MAVLink services, wired (DESIGN §6, §8).

One loop, driven by the plant (DESIGN §6.1): every *new* HIL_SENSOR is one vehicle step::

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
the vehicle.
"""

from __future__ import annotations

import select
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.commander.modes import FlightMode
from autopilot.commander.vehicle import Vehicle
from autopilot.core import FlightCore, warm_up
from autopilot.mavlink.commands import CommandService
from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.heartbeat import HeartbeatService, statustext
from autopilot.mavlink.hil_codec import UNKNOWN_TRUTH
from autopilot.mavlink.messages import MessageRegistry
from autopilot.mavlink.mission_service import MissionService
from autopilot.mavlink.offboard import OffboardService
from autopilot.mavlink.params_service import ParamService
from autopilot.mavlink.schedule_gate import ScheduleGate
from autopilot.mavlink.service import Outbox, mavlink
from autopilot.mavlink.simlink import SimLink
from autopilot.mavlink.telemetry import (
    ControllerSummary,
    EstimatorSummary,
    SensorHealth,
    TelemetryService,
    TelemetrySnapshot,
)
from autopilot.model import frames
from autopilot.model.airframe import Airframe, ConfigError
from autopilot.model.datatypes import ActuatorCommand, ActuatorState, SensorFrame
from autopilot.model.geo import Home
from autopilot.navigation.mission import MissionExecutor, MissionStore
from autopilot.params.store import ParamStore

__all__ = ["AutopilotConfig", "Autopilot"]

#: Parameters streamed per wall-clock tick of the loop (~20 ms): the whole list in well under 0.1 s.
PARAMS_PER_TICK = 40
#: Longest a step is held waiting for a scheduled offboard setpoint [s wall] (the plant
#: re-sends after 0.5 s and gives the autopilot up after 10 s; a loaded 2-core machine can
#: keep a ground-station script off the CPU for over a second).
AWAIT_SETPOINT_S = 3.0
#: Shortest wall-clock simulator silence counted as link loss [s] (the plant re-sends a
#: sample after 0.5 s of silence).
SIM_LOSS_WALL_FLOOR_S = 1.5
#: HEARTBEAT period while a step is held for the ground station [s wall].
HOLD_HEARTBEAT_S = 0.2
#: The offboard setpoint messages, routed straight to the offboard service.
_OFFBOARD_IDS = frozenset({mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
                           mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET})


@dataclass(frozen=True)
class AutopilotConfig:
    """Everything the process needs, from the command line (``autopilot.__main__``)."""

    sim_bind: tuple[str, int]
    gcs_bind: tuple[str, int]
    gcs_remote: tuple[str, int] | None
    api_bind: tuple[str, int]
    api_remote: tuple[str, int] | None
    sysid: int
    params_path: Path
    airframe_path: Path
    home: Home
    mag_field_W: np.ndarray
    imu_rate_hz: float
    feedback: str
    speed_hint: float
    sim_timeout_s: float | None
    signing_key: bytes | None
    persist: bool = True


#: The two sensor-health summaries the loop reports (immutable, so built once): every simulated
#: sensor present and healthy, with or without GPS.
_SENSORS_GPS = SensorHealth(gyro=True, accel=True, mag=True, baro=True, vision=True, gps_present=True,
                            gps=True)
_SENSORS_NO_GPS = SensorHealth(gyro=True, accel=True, mag=True, baro=True, vision=True, gps_present=False,
                               gps=False)


def _us(t_s: float) -> int:
    return int(t_s * 1e6)


class Autopilot:
    """The whole autopilot process minus argument parsing."""

    compid = mavlink.MAV_COMP_ID_AUTOPILOT1

    def __init__(self, cfg: AutopilotConfig):
        self.cfg = cfg
        self.airframe = Airframe.from_yaml(cfg.airframe_path)
        self.params = ParamStore.load(values_path=cfg.params_path, persist=cfg.persist)
        self.dt_s = 1.0 / cfg.imu_rate_hz
        # compile the numba kernels now, before the plant is answered (autopilot.core.warm_up)
        self.warm_up_s = warm_up(self.airframe, self.params, cfg.mag_field_W, self.dt_s)
        self.core = FlightCore(self.airframe, self.params, cfg.mag_field_W, self.dt_s, feedback=cfg.feedback)
        self.core.reset(
            ActuatorCommand(0, 0.0, 0.0, 0.0, 0.0, 0.0, False), ActuatorState(0.0, 0.0, 0.0, 0.0, 0.0)
        )
        self.home = cfg.home
        self.missions = MissionStore.from_params(self.params)
        self.executor = MissionExecutor(self.missions, self.home, self.params)
        self.vehicle = Vehicle(self.params, self.home, self.executor)
        # ground-station timeouts (GCS heartbeat, offboard stream, pre-flight disarm) wait on a
        # wall clock: scale them by the expected simulation speed
        self.vehicle.set_link_time_scale(cfg.speed_hint)
        self.outbox = Outbox()
        self.registry = MessageRegistry(self.outbox)
        # every stream's default rate is a parameter (or a constant): read each once, again after a change
        self.registry.use_rate_cache(True)
        self.params.on_change(lambda name, value: self.registry.invalidate_rates())
        sysid, compid = cfg.sysid, self.compid
        # Dispatch order matters: the mission service sees DO_SET_MISSION_CURRENT before the
        # command service answers it.
        self.mission_service = MissionService(self.missions, self.outbox, sysid, compid, self.home)
        self.param_service = ParamService(self.params, self.outbox, sysid, compid, PARAMS_PER_TICK)
        self.heartbeat = HeartbeatService(
            self.outbox, self.registry, self.vehicle, self.params, sysid, compid
        )
        self.commands = CommandService(self.outbox, self.registry, self.vehicle, self.home, sysid, compid)
        self.offboard = OffboardService(self.outbox, self.vehicle, self.params, sysid, compid)
        self.telemetry = TelemetryService(self.outbox, self.registry, self.params, self.home)
        self.commands.register_command_handler(
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
            lambda r: self.mission_service.set_current_command(int(r.param1), int(r.param2), self._now_us),
        )
        self.vehicle_services = [self.heartbeat, self.commands, self.offboard, self.telemetry, self.registry]
        self.wall_services = [self.param_service, self.mission_service]
        self.sim = SimLink(
            cfg.sim_bind[0],
            cfg.sim_bind[1],
            sysid,
            compid,
            home=self.home,
            link_timeout_s=self._sim_loss_wall_s(cfg),
            speed_factor=1.0,
        )
        # flying on the estimate, the truth is decoded only when telemetry forwards it
        self.sim.decode_truth = cfg.feedback == "truth"
        self.gcs = GcsLink("gcs", cfg.gcs_bind, cfg.gcs_remote, sysid, compid, cfg.signing_key)
        self.api = GcsLink("api", cfg.api_bind, cfg.api_remote, sysid, compid, cfg.signing_key)
        self.links = [self.gcs, self.api]
        self._peer_link: dict = {}
        self._now_us = 0
        self._stepped = False
        self.gate = ScheduleGate(self.vehicle)
        self._sim_lost_reported = False
        self._next_wall_hb = 0.0
        self.steps = 0
        self.step_wall_s = 0.0
        self._est_ok_reported: bool | None = None  # the estimator health last seen (None: no step yet)
        self._est_seen_ok = False  # healthy once: from then on, changes are reported

    def _sim_loss_wall_s(self, cfg: AutopilotConfig) -> float:
        """Wall seconds of simulator silence that count as link loss: the vehicle-time timeout
        (``--sim-timeout`` or COM_SIM_LOSS_T) scaled by the expected speed, but never below
        SIM_LOSS_WALL_FLOOR_S: in lockstep a stalled machine is not a lost link."""
        t = cfg.sim_timeout_s if cfg.sim_timeout_s is not None else float(self.params["COM_SIM_LOSS_T"])
        return max(t / cfg.speed_hint, SIM_LOSS_WALL_FLOOR_S)

    # --- messages out --------------------------------------------------------------------------
    def _flush(self) -> None:
        """Pack what the services produced (each link its own sequence numbers; links whose frame
        would be identical share one packing) and send it, one batch per destination."""
        items = self.outbox.drain()
        if not items:
            return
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
            for msg, peer in link.receive():
                self._peer_link[peer] = link
                if self.gate.defer(msg, peer, self._now_us):
                    continue
                self._dispatch(msg, peer, wall_us)

    def _dispatch(self, msg, peer, wall_us: int) -> None:
        if msg.get_msgId() in _OFFBOARD_IDS:
            # the bulk of a script's traffic: of all the services only offboard consumes these
            # (the others return False for them, untouched; tests/test_perf_fast_paths.py)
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
        sim_ok = not self._sim_lost_reported  # the first step after a loss reports it (failsafe action)
        vout = self.vehicle.step(now, nav, est_ok, sim_ok)
        out = self.core.control(frame, nav, vout.ref, vout.armed)
        self.sim.send_actuators(out.cmd)
        # --- ground-station side, after the plant has its answer ---
        self.mission_service.mission_mode = 1 if vout.mode is FlightMode.MISSION else 2
        if vout.mission_step is not None:
            for seq in vout.mission_step.reached:
                self.mission_service.item_reached(seq)
        self.telemetry.update_lazy(self._snapshot_builder(frame, nav, vout, est_ok, out), vout)
        for svc in self.vehicle_services:
            svc.tick(now)
        self._flush()  # while the plant computes the next step, not before this autopilot answers it
        self.core.advance_ahead()  # the next step's delayed-filter work, while the plant computes
        self.steps += 1
        self.step_wall_s += time.perf_counter() - c0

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
        why = "not aligned"
        if self.core.aligned and self.core.feedback != "truth":
            st = self.core.status()
            starved = "fix starved" if st.starved_fix else "IMU starved" if st.starved_imu else "unhealthy"
            why = st.reason or starved
        self._statustext(f"Estimator unhealthy: {why}", mavlink.MAV_SEVERITY_WARNING)

    def _snapshot_builder(self, frame: SensorFrame, nav, vout, est_ok: bool, out):
        """A function building this step's TelemetrySnapshot, for TelemetryService.update_lazy: it
        holds this step's values (the estimator status is this step's, cached by the core)."""
        core = self.core
        status = None if core.feedback == "truth" or not core.aligned else core.status()
        sensors = self._sensor_health(frame)
        now = frame.time_us
        truth_raw = None if self.sim.decode_truth else self.sim.truth_raw  # decoded on demand

        def build() -> TelemetrySnapshot:
            ctrl = out.control
            csum = None
            if ctrl is not None:
                csum = ControllerSummary(
                    v_ad=float(ctrl.v_ad),
                    increments=tuple(float(v) for v in (*ctrl.delta_tau, *ctrl.delta_force)),
                    saturated=bool(ctrl.saturated),
                    actuators=out.cmd,
                )
            truth = frame.truth
            if truth is UNKNOWN_TRUTH and truth_raw is not None:
                truth = self.sim.truth_from_raw(truth_raw)
            return TelemetrySnapshot(time_us=now, nav=nav, vehicle=vout,
                                     estimator=self._estimator_summary(est_ok, status), controller=csum,
                                     sensors=sensors, truth=truth)

        return build

    @staticmethod
    def _estimator_summary(ok: bool, h) -> EstimatorSummary:
        """From the core's status of the step (None: truth feedback or not aligned)."""
        if h is None:
            return EstimatorSummary(ok=ok, attitude_ok=ok, velocity_ok=ok, position_ok=ok)
        d = h.cov_diag.tolist()
        return EstimatorSummary(
            ok=ok,
            attitude_ok=ok,
            velocity_ok=ok,
            position_ok=ok and not h.starved_fix,
            pos_var_m2=(d[0], d[1], d[2]),
            vel_var=(d[3], d[4], d[5]),
            att_var_rad2=(d[6], d[7], d[8]),
            pos_horiz_ratio=float(h.fix_ratio),
            mag_ratio=float(h.mag_ratio),
        )

    @staticmethod
    def _sensor_health(frame: SensorFrame) -> SensorHealth:
        return _SENSORS_GPS if frame.gps is not None else _SENSORS_NO_GPS

    # --- the loop ------------------------------------------------------------------------------
    def poll_once(self, timeout_s: float = 0.02) -> None:
        """Wait for any input up to ``timeout_s``, then do all the work it brings."""
        rlist = [self.sim.fileno()] + [link.fileno() for link in self.links]
        try:
            ready, _, _ = select.select(rlist, [], [], timeout_s)
        except InterruptedError:
            ready = []
        if any(fd != self.sim.fileno() for fd in ready):
            self._receive_gcs()
        wall = time.monotonic()
        self.sim.heartbeat(wall)
        if self.sim.fileno() in ready:
            while True:
                step = self.sim.poll(0.0)
                if step is None:
                    break
                if step.is_new:
                    self._await_setpoints(step.frame.time_us)
                    self._step(step.frame, step.plant_restarted)
                    self._stepped = True
                    if self._sim_lost_reported:
                        self._sim_lost_reported = False
                        self._statustext("Simulator link back", mavlink.MAV_SEVERITY_INFO)
        if self.sim.link_lost(wall) and self._stepped and not self._sim_lost_reported:
            self._sim_lost_reported = True
            self._statustext("Simulator link lost: no sensor data", mavlink.MAV_SEVERITY_CRITICAL)
        wall_us = _us(wall)
        for svc in self.wall_services:
            svc.tick(wall_us)
        if (not self._stepped or self._sim_lost_reported) and wall >= self._next_wall_hb:
            self._next_wall_hb = wall + 1.0
            self.outbox.send(self.heartbeat.heartbeat())
        self._flush()

    def _await_setpoints(self, t_us: int) -> None:
        """Before stepping ``t_us``: run the deferred commands that are due, and hold the step
        (at most AWAIT_SETPOINT_S wall) while a scheduled offboard stream has not covered it
        (autopilot.mavlink.schedule_gate)."""
        self._run_deferred(t_us)
        if self.gate.holding(t_us):
            deadline = time.monotonic() + AWAIT_SETPOINT_S
            fds = [link.fileno() for link in self.links]
            next_hb = time.monotonic() + HOLD_HEARTBEAT_S
            while self.gate.holding(t_us):
                now = time.monotonic()
                left = deadline - now
                if left <= 0:
                    self.gate.give_up()
                    break
                ready, _, _ = select.select(fds, [], [], min(left, 0.01))
                if ready:
                    self._receive_gcs()
                    self._run_deferred(t_us)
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

    def close(self) -> None:
        self.sim.close()
        for link in self.links:
            link.close()


def mag_field_from_ned(field_ned) -> np.ndarray:
    return frames.w_from_ned(np.asarray(field_ned, dtype=float))


__all__ += ["ConfigError", "mag_field_from_ned"]
