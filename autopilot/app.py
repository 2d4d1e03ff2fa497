"""The autopilot process: the flight core, the vehicle and the MAVLink services, wired (design.md §6, §8).

:class:`Autopilot` builds the parts from an :class:`AutopilotConfig` (the command line of
``autopilot.__main__``): the airframe and parameters, the flight core (estimator, controller;
its numba kernels compiled before the plant is answered), the mission store and executor, the
vehicle (commander and navigator), the MAVLink services in their dispatch order, the simulator
link and the two ground-station links. The loop that runs them is :class:`autopilot.loop.Lockstep`.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.commander.vehicle import Vehicle
from autopilot.core import FlightCore, warm_up
from autopilot.flightlog.logger import FlightLogger
from autopilot.loop import Lockstep
from autopilot.mavlink.commands import CommandService
from autopilot.mavlink.component_metadata import ComponentMetadata
from autopilot.mavlink.failure_inject import FailureInjection
from autopilot.mavlink.ftp_service import FtpService, ftp_files
from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.heartbeat import HeartbeatService, statustext
from autopilot.mavlink.log_service import LogService
from autopilot.mavlink.messages import MessageRegistry
from autopilot.mavlink.mission_service import MissionService
from autopilot.mavlink.offboard import OffboardService
from autopilot.mavlink.params_service import ParamService
from autopilot.mavlink.schedule_gate import ScheduleGate
from autopilot.mavlink.service import Outbox, mavlink
from autopilot.mavlink.signing_setup import SigningSetup
from autopilot.mavlink.simlink import SimLink
from autopilot.mavlink.snapshot import SnapshotBuilder
from autopilot.mavlink.telemetry import TelemetryService
from autopilot.model import frames
from autopilot.model.airframe import Airframe, ConfigError
from autopilot.model.datatypes import ActuatorCommand, ActuatorState
from autopilot.model.geo import Home
from autopilot.navigation.mission import MissionExecutor, MissionStore
from autopilot.params.store import ParamStore
from autopilot.params.writer import CoalescedWriter

__all__ = ["AutopilotConfig", "Autopilot"]

#: Parameters streamed per wall-clock tick of the loop (~20 ms): the whole list in well under 0.1 s.
PARAMS_PER_TICK = 40
#: Shortest wall-clock simulator silence counted as link loss [s] (the plant re-sends a
#: sample after 0.5 s of silence).
SIM_LOSS_WALL_FLOOR_S = 1.5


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
    signing_key_file: Path | None = None  # where SETUP_SIGNING stores a new key (design.md §6.3)
    log_dir: Path | None = None  # flight logs (design.md §6.4); None: no logging


class Autopilot(Lockstep):
    """The whole autopilot process minus argument parsing: the parts wired, run by the loop
    (:meth:`~autopilot.loop.Lockstep.run`, :meth:`~autopilot.loop.Lockstep.poll_once`)."""

    compid = mavlink.MAV_COMP_ID_AUTOPILOT1

    def __init__(self, cfg: AutopilotConfig):
        super().__init__()
        self.cfg = cfg
        self.airframe = Airframe.from_yaml(cfg.airframe_path)
        # LOOP_HZ: the rate the control loop runs at, for the parameters' cross-constraints
        self.params = ParamStore.load(values_path=cfg.params_path, persist=cfg.persist,
                                      context={"LOOP_HZ": float(cfg.imu_rate_hz)})
        if self.params.persist:  # the values file written off the loop, coalesced (design.md §6.2)
            self.params.attach_writer(CoalescedWriter(self.params))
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
            self.outbox, self.registry, self.vehicle, self.params, sysid, compid,
            capabilities=mavlink.MAV_PROTOCOL_CAPABILITY_FTP,
        )
        self.commands = CommandService(self.outbox, self.registry, self.vehicle, self.home, sysid, compid)
        self.offboard = OffboardService(self.outbox, self.vehicle, self.params, sysid, compid)
        self.telemetry = TelemetryService(self.outbox, self.registry, self.params, self.home)
        self.commands.register_command_handler(
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
            lambda r: self.mission_service.set_current_command(int(r.param1), int(r.param2), self._now_us),
        )
        self.vehicle_services = [self.heartbeat, self.commands, self.offboard, self.telemetry, self.registry]
        # MAV_CMD_INJECT_FAILURE: SYS_FAILURE_EN, relayed to the plant (design.md §3.9); the
        # simulator link is made below, so the relay looks it up when called
        self.failures = FailureInjection(self.params, lambda u, t, i: self.sim.send_failure(u, t, i),
                                         lambda text: self.vehicle.event(text, mavlink.MAV_SEVERITY_WARNING))
        self.commands.register_command_handler(mavlink.MAV_CMD_INJECT_FAILURE, self.failures.handle)
        self.wall_services = [self.param_service, self.mission_service]
        # MAVLink FTP (read-only: the parameter set, the component metadata files; design.md §6.2)
        self.files = ftp_files(self.params)
        self.component_metadata = ComponentMetadata(self.params.specs, self.files, self.registry, compid,
                                                    self.heartbeat.version)
        self.wall_services.append(FtpService(self.files, self.outbox, sysid, compid))
        self.sim = SimLink(
            cfg.sim_bind[0],
            cfg.sim_bind[1],
            sysid,
            compid,
            home=self.home,
            link_timeout_s=self._sim_loss_wall_s(cfg),
            speed_factor=1.0,
            report=self._sim_report,
        )
        # flying on the estimate, the truth is decoded only when telemetry forwards it
        self.sim.decode_truth = cfg.feedback == "truth"
        self.params.on_change(self._apply_param)
        self.gcs = GcsLink("gcs", cfg.gcs_bind, cfg.gcs_remote, sysid, compid, cfg.signing_key)
        self.api = GcsLink("api", cfg.api_bind, cfg.api_remote, sysid, compid, cfg.signing_key)
        self.links = [self.gcs, self.api]
        # SETUP_SIGNING: disarmed, loopback only (design.md §6.3)
        self.wall_services.append(SigningSetup(self.outbox, self.vehicle, self.links, sysid, compid,
                                               cfg.signing_key_file))
        # flight logs: one ULog per armed flight, served by the log protocol (design.md §6.4)
        self.flight_log = FlightLogger(cfg.log_dir, self.params, self._log_problem,
                                       info={"ver_sw": self.heartbeat.version, "sys_id": int(sysid)})
        self.wall_services.append(LogService(self.flight_log, self.outbox, sysid, compid))
        self.gate = ScheduleGate(self.vehicle, lambda: self.offboard.owner)  # per source (design.md §6.3)
        self.snapshots = SnapshotBuilder(self.core, self.sim)
        self.boot_warnings = [f"Param refused at load: {p}" for p in self.params.load_problems]

    def _sim_report(self, text: str) -> None:
        """The simulator link's once-per-session reports (a foreign sender dropped, a sample
        refused): on standard error and, as a warning STATUSTEXT, to the ground stations."""
        print(text, file=sys.stderr, flush=True)
        for m in statustext(f"Sim link: {text.removeprefix('simlink: ')}", mavlink.MAV_SEVERITY_WARNING):
            self.outbox.send(m)

    def _apply_param(self, name: str, value: float) -> None:
        """What the process shell itself reads of the parameters, applied when set (design.md
        §6.2): COM_SIM_LOSS_T (unless ``--sim-timeout`` overrides it)."""
        if name == "COM_SIM_LOSS_T" and self.cfg.sim_timeout_s is None:
            self.sim.link_timeout_s = self._sim_loss_wall_s(self.cfg)

    def _sim_loss_wall_s(self, cfg: AutopilotConfig) -> float:
        """Wall seconds of simulator silence that count as link loss: the vehicle-time timeout
        (``--sim-timeout`` or COM_SIM_LOSS_T) scaled by the expected speed, but never below
        SIM_LOSS_WALL_FLOOR_S: in lockstep a stalled machine is not a lost link."""
        t = cfg.sim_timeout_s if cfg.sim_timeout_s is not None else float(self.params["COM_SIM_LOSS_T"])
        return max(t / cfg.speed_hint, SIM_LOSS_WALL_FLOOR_S)

    def _log_problem(self, text: str) -> None:
        """The flight logger stopped (reported once): stderr and a STATUSTEXT."""
        print(f"navig8-autopilot: {text}", file=sys.stderr, flush=True)
        for m in statustext(text, mavlink.MAV_SEVERITY_WARNING):
            self.outbox.send(m)

    def close(self) -> None:
        if self.params.writer is not None:
            self.params.writer.close()  # what is pending is written before the process ends
        self.flight_log.close()
        self.sim.close()
        for link in self.links:
            link.close()


def mag_field_from_ned(field_ned) -> np.ndarray:
    return frames.w_from_ned(np.asarray(field_ned, dtype=float))


__all__ += ["ConfigError", "mag_field_from_ned"]
