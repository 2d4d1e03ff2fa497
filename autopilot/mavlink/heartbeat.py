"""Identity: HEARTBEAT, AUTOPILOT_VERSION, the standard-modes messages, STATUSTEXT (design.md §6.2).

mavlink.io "Heartbeat/Connection Protocol": HEARTBEAT at 1 Hz from component 1
(MAV_COMP_ID_AUTOPILOT1), ``type`` MAV_TYPE_TRICOPTER (ground stations show multirotor
controls), ``autopilot`` MAV_AUTOPILOT_PX4 (the identity every client decodes the PX4 custom
modes by: QGroundControl's PX4 plugin, pymavlink's ``mode_string_v10`` and MAVProxy's ``mode``,
MAVSDK; with MAV_AUTOPILOT_GENERIC they show a number, docs/mavlink.md "Ground stations"),
``base_mode`` with CUSTOM_MODE_ENABLED and SAFETY_ARMED
(:func:`autopilot.commander.modes.base_mode_flags`), ``custom_mode`` in PX4's main/sub layout,
``system_status`` STANDBY (disarmed), ACTIVE (armed) or CRITICAL (armed with a failsafe active);
with the simulator link lost (no sensor data: the vehicle cannot navigate) EMERGENCY when armed
and CRITICAL when disarmed (design.md §6.3).
A ground station is whoever sends a HEARTBEAT of type MAV_TYPE_GCS; each one refreshes the
vehicle's GCS-loss failsafe timer.

"Standard Modes Protocol": AVAILABLE_MODES (one message per mode, requested with
MAV_CMD_REQUEST_MESSAGE param2 = mode index from 1, or 0 for all), CURRENT_MODE (on every mode
change and at SR_CURRENT_MODE), MAV_CMD_DO_SET_STANDARD_MODE (in commands.py). The mode set is
static, so AVAILABLE_MODES_MONITOR (sent only after a change) is never sent. These messages
are in the ``development`` dialect (a superset of common); the shell's MAVLink 2 encoder packs
any message object, and a ground station needs that dialect to decode them.

"Camera/Autopilot version": AUTOPILOT_VERSION with the capabilities actually implemented:
MAVLINK2, PARAM_ENCODE_BYTEWISE, MISSION_INT, COMMAND_INT, SET_POSITION_TARGET_LOCAL_NED,
SET_ATTITUDE_TARGET (pitch only, see offboard.py), and what the shell adds for the services it
wires (FTP, :mod:`autopilot.mavlink.ftp_service`). As a PX4 identity, ``flight_sw_version`` is
the PX4 release whose interface the autopilot follows (:data:`PX4_INTERFACE_VERSION`: custom
modes, standard modes, command and parameter-protocol behaviour; QGroundControl's PX4 plugin
warns about releases older than it supports), and ``middleware_sw_version`` is Navig8's own
version, both ``major<<24 | minor<<16 | patch<<8 | FIRMWARE_VERSION_TYPE``.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import development as dev

from autopilot.commander.modes import MODE_TABLE, base_mode_flags, mode_info
from autopilot.mavlink.messages import MessageRegistry, MessageRequest
from autopilot.mavlink.service import Outbox, Peer, mavlink
from autopilot.mavlink.validate import integral
from autopilot.params.store import ParamStore

__all__ = ["HeartbeatService", "statustext", "CAPABILITIES", "STATUSTEXT_LEN", "HEARTBEAT_HZ",
           "PX4_INTERFACE_VERSION"]

M = mavlink
HEARTBEAT_HZ = 1.0  # mavlink.io heartbeat protocol: 1 Hz
STATUSTEXT_LEN = 50  # STATUSTEXT.text is char[50]
MODE_NAME_LEN = 35  # AVAILABLE_MODES.mode_name is char[35] (null-terminated)
MAVLINK_VERSION = 3  # HEARTBEAT.mavlink_version for MAVLink 2
#: AUTOPILOT_VERSION.flight_sw_version: the PX4 release whose interface is followed (the first
#: with the standard modes protocol, AVAILABLE_MODES / CURRENT_MODE).
PX4_INTERFACE_VERSION = "1.15.0"

CAPABILITIES = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET)


def statustext(text: str, severity: int = M.MAV_SEVERITY_INFO, msg_id: int = 0) -> list:
    """STATUSTEXT message(s) for ``text``: split in 50-character chunks when longer, with the
    MAVLink 2 ``id``/``chunk_seq`` fields (``msg_id``: 1..65535, unique per text; mavlink.io
    "STATUSTEXT": a chunk shorter than 50 characters ends the text)."""
    raw = text.encode("utf-8", "replace")
    if len(raw) <= STATUSTEXT_LEN:
        return [M.MAVLink_statustext_message(severity, raw, 0, 0)]
    chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)]
    if len(chunks[-1]) == STATUSTEXT_LEN:
        chunks.append(b"")  # a full last chunk needs an empty (NUL) terminator chunk
    ident = msg_id if msg_id else 1
    return [M.MAVLink_statustext_message(severity, c, ident, k) for k, c in enumerate(chunks)]


def _version_word(version: str) -> int:
    """AUTOPILOT_VERSION.flight_sw_version: major<<24 | minor<<16 | patch<<8 | FIRMWARE_VERSION_TYPE."""
    parts = [int(p) if p.isdigit() else 0 for p in (version.split(".") + ["0", "0", "0"])[:3]]
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8 | \
        M.FIRMWARE_VERSION_TYPE_DEV


class HeartbeatService:
    """HEARTBEAT stream, GCS heartbeat tracking, AUTOPILOT_VERSION and the standard modes.

    Parameters
    ----------
    outbox : where messages go.
    registry : streams/providers (HEARTBEAT, CURRENT_MODE streams; AUTOPILOT_VERSION,
        AVAILABLE_MODES, CURRENT_MODE, HEARTBEAT requestable).
    vehicle : the :class:`autopilot.commander.vehicle.Vehicle` (reads ``mode``, ``armed``,
        ``intended_mode``, ``failsafe_active``, ``failsafes``; calls ``notify_gcs_heartbeat``).
    params : for SR_CURRENT_MODE.
    sysid, compid : ours (compid 1 = MAV_COMP_ID_AUTOPILOT1).
    version : software version for AUTOPILOT_VERSION (``"major.minor.patch"``).
    capabilities : MAV_PROTOCOL_CAPABILITY bits of the services the shell wired, added to
        :data:`CAPABILITIES` (FTP when the FTP server runs).
    """

    def __init__(self, outbox: Outbox, registry: MessageRegistry, vehicle, params: ParamStore,
                 sysid: int, compid: int = M.MAV_COMP_ID_AUTOPILOT1, version: str = "0.1.0",
                 capabilities: int = 0):
        self.outbox, self.registry, self.vehicle, self.params = outbox, registry, vehicle, params
        self.sysid, self.compid, self.version = sysid, compid, version
        self.capabilities = CAPABILITIES | int(capabilities)
        self.gcs_peers: dict[Peer, int] = {}  # peer -> last GCS heartbeat [µs]
        self._announced_mode = None
        registry.register_stream(M.MAVLINK_MSG_ID_HEARTBEAT, lambda now: [self.heartbeat()],
                                 HEARTBEAT_HZ, fixed=True)
        registry.register_stream(dev.MAVLINK_MSG_ID_CURRENT_MODE, lambda now: [self.current_mode()],
                                 lambda: params["SR_CURRENT_MODE"])
        registry.register_message_provider(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                           lambda req: [self.autopilot_version()])
        registry.register_message_provider(dev.MAVLINK_MSG_ID_AVAILABLE_MODES, self._available_modes)

    # --- messages ---------------------------------------------------------------------------
    def heartbeat(self) -> mavlink.MAVLink_heartbeat_message:
        v = self.vehicle
        if v.failsafe_active and "sim_link_loss" in v.failsafes:
            status = M.MAV_STATE_EMERGENCY if v.armed else M.MAV_STATE_CRITICAL
        elif not v.armed:
            status = M.MAV_STATE_STANDBY
        elif v.failsafe_active:
            status = M.MAV_STATE_CRITICAL
        else:
            status = M.MAV_STATE_ACTIVE
        return M.MAVLink_heartbeat_message(M.MAV_TYPE_TRICOPTER, M.MAV_AUTOPILOT_PX4,
                                           base_mode_flags(v.mode, v.armed), v.mode.custom_mode, status,
                                           MAVLINK_VERSION)

    def autopilot_version(self) -> mavlink.MAVLink_autopilot_version_message:
        uid = (self.sysid << 8) | self.compid  # unique per vehicle on one machine
        z8 = [0] * 8
        return M.MAVLink_autopilot_version_message(
            capabilities=self.capabilities, flight_sw_version=_version_word(PX4_INTERFACE_VERSION),
            middleware_sw_version=_version_word(self.version), os_sw_version=0, board_version=0,
            flight_custom_version=z8, middleware_custom_version=z8, os_custom_version=z8, vendor_id=0,
            product_id=0, uid=uid, uid2=[0] * 18)

    def current_mode(self) -> dev.MAVLink_current_mode_message:
        v = self.vehicle
        return dev.MAVLink_current_mode_message(mode_info(v.mode).standard_mode, v.mode.custom_mode,
                                                v.intended_mode.custom_mode)

    def available_mode(self, index: int) -> dev.MAVLink_available_modes_message:
        """AVAILABLE_MODES for ``index`` (from 1). Per the spec, names only for non-standard modes."""
        info = MODE_TABLE[index - 1]
        name = b"" if info.standard_mode != M.MAV_STANDARD_MODE_NON_STANDARD else \
            info.name.encode()[:MODE_NAME_LEN - 1]
        return dev.MAVLink_available_modes_message(len(MODE_TABLE), index, info.standard_mode,
                                                   info.mode.custom_mode, 0, name)

    def _available_modes(self, req: MessageRequest) -> list:
        raw = req.params[0] if req.params else 0.0
        idx = integral(raw, 0, len(MODE_TABLE))
        if idx is None:
            raise ValueError(f"AVAILABLE_MODES index {raw} out of range")
        if idx == 0:
            return [self.available_mode(i) for i in range(1, len(MODE_TABLE) + 1)]
        return [self.available_mode(idx)]

    # --- Service ----------------------------------------------------------------------------
    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        if msg.get_type() != "HEARTBEAT":
            return False
        if msg.type == M.MAV_TYPE_GCS:
            self.gcs_peers[peer] = now_us
            self.vehicle.notify_gcs_heartbeat(now_us)
        return True

    def tick(self, now_us: int) -> None:
        """CURRENT_MODE on every mode change (the periodic copies come from the registry)."""
        key = (self.vehicle.mode, self.vehicle.intended_mode)
        if key != self._announced_mode:
            if self._announced_mode is not None:
                self.outbox.send(self.current_mode())
            self._announced_mode = key
