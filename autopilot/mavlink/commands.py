"""The command protocol: COMMAND_LONG / COMMAND_INT -> COMMAND_ACK (design.md §6.2; docs/mavlink.md).

mavlink.io "Command Protocol": every command addressed to us (system id, component 1 or 0) is
answered with exactly one COMMAND_ACK, to the sender (``target_system/component`` = its ids):

* MAV_RESULT_ACCEPTED — valid and executed;
* MAV_RESULT_TEMPORARILY_REJECTED — valid but not now (wrong state; retrying later can work:
  pre-arm checks failing, disarm in the air, offboard without a setpoint stream, ...);
* MAV_RESULT_DENIED — invalid parameters (unknown mode numbers, message id we cannot stream, ...);
* MAV_RESULT_FAILED — MAV_CMD_DO_SET_STANDARD_MODE of a mode not flown (as that command's
  definition requires);
* MAV_RESULT_UNSUPPORTED — any command not listed below.

Supported: COMPONENT_ARM_DISARM (param1 1/0, param2 21196 forces), NAV_TAKEOFF (param7 /
COMMAND_INT z: altitude above the takeoff point; NaN or 0 -> MIS_TAKEOFF_ALT; COMMAND_INT in
MAV_FRAME_GLOBAL(_INT) gives it AMSL; a COMMAND_LONG param7 at or above the home altitude AMSL is
read as AMSL, as PX4 and QGroundControl's guided takeoff use it, one below it as height above the
takeoff point, as pymavlink scripts and MAVProxy's ``takeoff`` send it), NAV_LAND,
NAV_RETURN_TO_LAUNCH, DO_SET_MODE (PX4 form: param1 with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
param2 main mode, param3 sub mode),
DO_SET_STANDARD_MODE, SET_MESSAGE_INTERVAL, REQUEST_MESSAGE (ACK first, then the message, to the
requester), REQUEST_AUTOPILOT_CAPABILITIES and GET_HOME_POSITION (legacy forms of REQUEST_MESSAGE),
DO_REPOSITION (lat/lon/alt; COMMAND_LONG altitude AMSL, COMMAND_INT per frame; NaN / INT32_MAX =
keep), MISSION_START (AUTO.MISSION).
The legacy SET_MODE message is honoured too and acknowledged as DO_SET_MODE, as PX4 does.
A COMMAND_LONG retransmission (``confirmation`` > 0, same sender, command and parameters as
the last one executed) is answered with the first result and not executed again, so a lost ACK
never turns an accepted takeoff into a rejected one.
Other services may claim further commands with :meth:`CommandService.register_command_handler`;
a service that consumes its own COMMAND_LONGs (the mission service's DO_SET_MISSION_CURRENT)
must be dispatched before this one, which answers everything it sees.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.commander.modes import FlightMode, decode_custom_mode, mode_from_standard
from autopilot.commander.vehicle import FORCE_MAGIC, Vehicle
from autopilot.mavlink.messages import MessageRegistry, MessageRequest
from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink
from autopilot.mavlink.validate import MSG_ID_MAX, integral
from autopilot.model.frames import w_from_ned
from autopilot.model.geo import Home

__all__ = ["CommandService", "CommandRequest", "INT32_MAX"]

M = mavlink
INT32_MAX = 2**31 - 1  # COMMAND_INT x/y "not set"
DEG_E7 = 1e7
_GLOBAL_AMSL = (M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT)
_GLOBAL_REL = (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
#: DO_REPOSITION's altitude may differ from home's by at most this much [m].
REPOSITION_ALT_MAX_M = 10_000.0


def _nan_or_within(x: float, limit: float) -> bool:
    """NaN ("keep") or a finite value with ``|x| <= limit``."""
    return math.isnan(x) or (math.isfinite(x) and abs(x) <= limit)


@dataclass(frozen=True)
class CommandRequest:
    """One command, COMMAND_LONG or COMMAND_INT. For COMMAND_INT, ``x``/``y`` are the raw
    int32 values and ``params[4:6]`` hold them as floats; ``frame`` is None for COMMAND_LONG."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int | None
    x: int | None
    y: int | None
    src: tuple[int, int]
    peer: Peer
    now_us: int

    @property
    def is_int(self) -> bool:
        return self.frame is not None

    # the COMMAND_LONG field names, for handlers registered by other services
    param1 = property(lambda self: self.params[0])
    param2 = property(lambda self: self.params[1])
    param3 = property(lambda self: self.params[2])
    param4 = property(lambda self: self.params[3])
    param5 = property(lambda self: self.params[4])
    param6 = property(lambda self: self.params[5])
    param7 = property(lambda self: self.params[6])


class CommandService:
    """COMMAND_LONG / COMMAND_INT / SET_MODE for the Vehicle (module doc)."""

    def __init__(self, outbox: Outbox, registry: MessageRegistry, vehicle: Vehicle, home: Home,
                 sysid: int, compid: int = M.MAV_COMP_ID_AUTOPILOT1):
        self.outbox, self.registry, self.vehicle, self.home = outbox, registry, vehicle, home
        self.sysid, self.compid = sysid, compid
        self._handlers: dict[int, Callable[[CommandRequest], int]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            M.MAV_CMD_NAV_TAKEOFF: self._takeoff,
            M.MAV_CMD_NAV_LAND: lambda r: self.vehicle.land(),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda r: self.vehicle.rtl(),
            M.MAV_CMD_DO_SET_MODE: self._set_mode,
            M.MAV_CMD_DO_SET_STANDARD_MODE: self._set_standard_mode,
            M.MAV_CMD_SET_MESSAGE_INTERVAL: self._set_interval,
            M.MAV_CMD_DO_REPOSITION: self._reposition,
            M.MAV_CMD_MISSION_START: self._mission_start,
        }

        self._last_action: tuple[tuple, int] | None = None  # (sender + command + params, result)

    def register_command_handler(self, command: int, fn: Callable[[CommandRequest], int]) -> None:
        """Let another service implement ``command``; ``fn`` returns the MAV_RESULT."""
        self._handlers[int(command)] = fn

    # --- Service ----------------------------------------------------------------------------
    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        kind = msg.get_type()
        if kind == "SET_MODE":
            return self._legacy_set_mode(msg, peer)
        if kind not in ("COMMAND_LONG", "COMMAND_INT"):
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return False
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "COMMAND_LONG":
            req = CommandRequest(msg.command, (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                                               msg.param6, msg.param7), None, None, None, src, peer, now_us)
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
            req = CommandRequest(msg.command, params, msg.frame, msg.x, msg.y, src, peer, now_us)
        if req.command == M.MAV_CMD_REQUEST_MESSAGE:
            self._request_message(req)
        elif req.command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._request_legacy(req, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        elif req.command == M.MAV_CMD_GET_HOME_POSITION:
            self._request_legacy(req, M.MAVLINK_MSG_ID_HOME_POSITION)
        else:
            key = (peer, src, req.command, tuple("nan" if x != x else x for x in req.params))
            last = self._last_action
            if kind == "COMMAND_LONG" and msg.confirmation > 0 and last is not None and last[0] == key:
                self._ack(req, last[1])  # a retransmission (our ACK was lost): answer, don't redo
                return True
            fn = self._handlers.get(req.command)
            result = M.MAV_RESULT_UNSUPPORTED if fn is None else int(fn(req))
            self._last_action = (key, result)
            self._ack(req, result)
        return True

    def tick(self, now_us: int) -> None:
        pass

    def _ack(self, req: CommandRequest, result: int) -> None:
        self.outbox.reply(req.peer, M.MAVLink_command_ack_message(
            command=req.command, result=result, progress=0, result_param2=0,
            target_system=req.src[0], target_component=req.src[1]))

    # --- handlers ---------------------------------------------------------------------------
    def _arm_disarm(self, r: CommandRequest) -> int:
        force = int(r.params[1]) == FORCE_MAGIC if math.isfinite(r.params[1]) else False
        if r.params[0] == 1.0:
            return self.vehicle.arm(r.now_us, force=force)
        if r.params[0] == 0.0:
            return self.vehicle.disarm(r.now_us, force=force)
        return M.MAV_RESULT_DENIED

    def _takeoff(self, r: CommandRequest) -> int:
        alt = float(r.params[6])
        if math.isinf(alt):
            return M.MAV_RESULT_DENIED
        if r.is_int and r.frame in _GLOBAL_AMSL and math.isfinite(alt) and alt != 0.0:
            alt -= self.home.alt_m
        elif not r.is_int and math.isfinite(alt) and alt >= self.home.alt_m > 0.0:
            alt -= self.home.alt_m  # PX4's reading of COMMAND_LONG param7 (AMSL): QGroundControl's
        elif r.is_int and r.frame not in _GLOBAL_REL + (M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_MISSION):
            return M.MAV_RESULT_DENIED
        # no takeoff higher than a takeoff altitude the parameter itself could hold
        if math.isfinite(alt) and alt > self.vehicle.params.specs["MIS_TAKEOFF_ALT"].max:
            return M.MAV_RESULT_DENIED
        return self.vehicle.takeoff(alt)

    def _set_mode(self, r: CommandRequest) -> int:
        base, main, sub = r.params[0], r.params[1], r.params[2]
        if not all(math.isfinite(v) for v in (base, main, sub)):
            return M.MAV_RESULT_DENIED
        if not int(base) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_DENIED  # only the custom (PX4 main/sub) form is understood
        return self.vehicle.set_mode(int(main), int(sub))

    def _set_standard_mode(self, r: CommandRequest) -> int:
        mode = mode_from_standard(int(r.params[0])) if math.isfinite(r.params[0]) else None
        if mode is None:
            return M.MAV_RESULT_FAILED
        return self.vehicle.set_flight_mode(mode)

    def _set_interval(self, r: CommandRequest) -> int:
        msg_id = integral(r.params[0], 0, MSG_ID_MAX)
        if msg_id is None:
            return M.MAV_RESULT_DENIED
        return self.registry.set_interval(msg_id, r.params[1])

    def _mission_start(self, r: CommandRequest) -> int:
        return self.vehicle.set_flight_mode(FlightMode.MISSION)

    def _reposition(self, r: CommandRequest) -> int:
        p = r.params
        if r.is_int:
            if r.frame not in _GLOBAL_AMSL + _GLOBAL_REL:
                return M.MAV_RESULT_DENIED
            lat = math.nan if r.x == INT32_MAX else r.x / DEG_E7
            lon = math.nan if r.y == INT32_MAX else r.y / DEG_E7
            alt = p[6] + self.home.alt_m if r.frame in _GLOBAL_REL else p[6]
        else:
            lat, lon, alt = p[4], p[5], p[6]
        # NaN keeps the current target's coordinate; anything else must be a place on Earth
        if not (_nan_or_within(lat, 90.0) and _nan_or_within(lon, 180.0)
                and _nan_or_within(alt - self.home.alt_m, REPOSITION_ALT_MAX_M)):
            return M.MAV_RESULT_DENIED
        h = self.home
        north, east, down = h.to_local(0.0 if math.isnan(lat) else lat, 0.0 if math.isnan(lon) else lon,
                                       0.0 if math.isnan(alt) else alt)
        ned = np.array([math.nan if math.isnan(lat) else north, math.nan if math.isnan(lon) else east,
                        math.nan if math.isnan(alt) else down])
        pos_W = w_from_ned(ned)
        psi = -math.radians(p[3]) if math.isfinite(p[3]) else math.nan
        speed = float(p[0]) if math.isfinite(p[0]) and p[0] > 0 else None
        return self.vehicle.reposition(pos_W, psi, speed)

    def _request_message(self, r: CommandRequest) -> None:
        msg_id = integral(r.params[0], 0, MSG_ID_MAX)
        if msg_id is None:
            self._ack(r, M.MAV_RESULT_DENIED)
            return
        result, msgs = self.registry.request(MessageRequest(msg_id, tuple(r.params[1:6]), r.now_us, r.peer))
        self._ack(r, result)
        for m in msgs:
            self.outbox.reply(r.peer, m)

    def _request_legacy(self, r: CommandRequest, msg_id: int) -> None:
        """REQUEST_AUTOPILOT_CAPABILITIES (param1 1 = send; 0 = nothing) and GET_HOME_POSITION."""
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION and r.params[0] not in (0.0, 1.0):
            self._ack(r, M.MAV_RESULT_DENIED)
            return
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION and r.params[0] == 0.0:
            self._ack(r, M.MAV_RESULT_ACCEPTED)
            return
        result, msgs = self.registry.request(MessageRequest(msg_id, (), r.now_us, r.peer))
        self._ack(r, result)
        for m in msgs:
            self.outbox.reply(r.peer, m)

    def _legacy_set_mode(self, msg, peer: Peer) -> bool:
        if msg.target_system not in (0, self.sysid):
            return False
        if msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            result = self.vehicle.set_mode(*decode_custom_mode(msg.custom_mode))
        else:
            result = M.MAV_RESULT_DENIED
        self.outbox.reply(peer, M.MAVLink_command_ack_message(
            command=M.MAV_CMD_DO_SET_MODE, result=result, progress=0, result_param2=0,
            target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent()))
        return True
