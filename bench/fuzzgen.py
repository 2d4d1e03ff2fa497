"""Structure-aware MAVLink fuzz packets for the autopilot's ports (design.md §6.3).

Valid MAVLink 2 frames of every message type a port handles, with hostile field values (NaN,
±inf, ±1e30, the integer limits, random bytes in strings, targets for us and for others,
spoofed source ids), mixed with frames broken on purpose (truncated, oversized, bit flips,
a wrong CRC, MAVLink 1, an unknown message id) and plain random bytes. Deterministic: the same
seed gives the same packets, so a crash found by ``bench/fuzz.py`` reproduces.

Used by ``bench/fuzz.py`` (processes, ≥ 100 000 packets per port) and by the property tests
(``tests/unit/test_fuzz_services.py``, in process, a few thousand).
"""

from __future__ import annotations

import math
import random
import struct

from pymavlink.dialects.v20 import development as dev

from autopilot.mavlink.actuator_telemetry import MAVLink_esc_status_message

__all__ = ["GCS_MESSAGES", "HIL_MESSAGES", "STATE_COMMANDS", "Fuzzer"]

#: What the ground-station and API ports handle (the services' ``handle``), fuzzed by type.
GCS_MESSAGES = (
    "HEARTBEAT", "COMMAND_LONG", "COMMAND_INT", "SET_MODE", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ",
    "PARAM_SET", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT",
    "SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET", "SYSTEM_TIME", "TIMESYNC", "PING",
    "MANUAL_CONTROL", "FILE_TRANSFER_PROTOCOL", "LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "SETUP_SIGNING",
    "LOG_ERASE", "LOG_REQUEST_END",
)
#: What the simulator port handles.
HIL_MESSAGES = ("HEARTBEAT", "HIL_SENSOR", "VISION_POSITION_ESTIMATE", "HIL_GPS", "HIL_STATE_QUATERNION",
                "ODOMETRY", "HIL_ACTUATOR_CONTROLS", "ESC_STATUS", "ACTUATOR_OUTPUT_STATUS")
#: Messages the simulator link speaks that the pinned pymavlink dialect does not define.
_EXTRA_CLASSES = {"ESC_STATUS": MAVLink_esc_status_message}
#: Commands that change the arming state or the mode when their parameters are valid: a fuzzer
#: that wants no intended state change leaves them out (``bench/fuzz.py --no-state-commands``).
STATE_COMMANDS = frozenset({
    dev.MAV_CMD_COMPONENT_ARM_DISARM, dev.MAV_CMD_NAV_TAKEOFF, dev.MAV_CMD_NAV_LAND,
    dev.MAV_CMD_NAV_RETURN_TO_LAUNCH, dev.MAV_CMD_DO_SET_MODE, dev.MAV_CMD_DO_SET_STANDARD_MODE,
    dev.MAV_CMD_DO_REPOSITION, dev.MAV_CMD_MISSION_START, dev.MAV_CMD_DO_FLIGHTTERMINATION,
    dev.MAV_CMD_NAV_LOITER_UNLIM, dev.MAV_CMD_DO_SET_MISSION_CURRENT,
})
#: Commands worth aiming at (handled, or handled by other stacks and historically fragile).
COMMANDS = sorted(STATE_COMMANDS | {
    dev.MAV_CMD_SET_MESSAGE_INTERVAL, dev.MAV_CMD_REQUEST_MESSAGE, dev.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    dev.MAV_CMD_GET_HOME_POSITION, dev.MAV_CMD_PREFLIGHT_STORAGE, dev.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
    dev.MAV_CMD_DO_SET_HOME, dev.MAV_CMD_REQUEST_PROTOCOL_VERSION, dev.MAV_CMD_DO_CHANGE_SPEED,
})
FLOAT_EDGES = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4028235e38, -3.4028235e38, 1e-45, -0.0, 0.0,
               1.0, -1.0, 0.5, 2.0**31, -2.0**31, 2.0**24, 21196.0, 435.0, 511.0, 512.0)
MESSAGE_IDS = (30, 31, 32, 33, 74, 105, 107, 113, 115, 148, 242, 245, 253, 331, 395, 397, 435, 436, 12915)
#: MAVLink FTP (design.md §6.2): every opcode and a few past them, the paths served and escapes.
FTP_OPCODES = tuple(range(0, 18)) + (128, 129, 255)
FTP_PATHS = (b"@PARAM/param.pck", b"@PARAM/param.pck?withdefaults=1", b"/component/general.json",
             b"component/parameters.json", b"/", b"component", b"../etc/passwd", b"/@PARAM/../../x", b"",
             b"A" * 239, b"\xff\xfe", b"component/general.json\x00junk")
_INT_LIMITS = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
               "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1), "char": (0, 255)}


class Fuzzer:
    """Hostile datagrams for a port (module doc).

    Parameters
    ----------
    seed : the generator's seed.
    messages : message type names to build.
    target : (sysid, compid) of the vehicle; a fraction of the frames targets it exactly.
    exclude_commands : command ids never put in a COMMAND_LONG/INT (e.g. :data:`STATE_COMMANDS`).
    broken_fraction, random_fraction : shares of broken frames and of plain random bytes.
    param_ids : the names PARAM_SET / PARAM_REQUEST_READ use (default: a mix of real names,
        junk and random bytes).
    """

    def __init__(self, seed: int, messages=GCS_MESSAGES, *, target=(1, 1), exclude_commands=frozenset(),
                 broken_fraction: float = 0.15, random_fraction: float = 0.05, param_ids=None):
        self.param_ids = tuple(param_ids) if param_ids is not None else None
        self.rng = random.Random(seed)
        self.classes = [_EXTRA_CLASSES[name] if name in _EXTRA_CLASSES
                        else dev.mavlink_map[getattr(dev, f"MAVLINK_MSG_ID_{name}")] for name in messages]
        self.target = target
        self.commands = [c for c in COMMANDS if c not in exclude_commands]
        self.exclude = frozenset(exclude_commands)
        self.broken_fraction, self.random_fraction = broken_fraction, random_fraction

    # --- field values -----------------------------------------------------------------------
    def _float(self) -> float:
        r = self.rng.random()
        if r < 0.5:
            return self.rng.choice(FLOAT_EDGES)
        if r < 0.8:
            return self.rng.uniform(-1e4, 1e4)
        return struct.unpack("<f", self.rng.randbytes(4))[0]

    def _int(self, kind: str) -> int:
        lo, hi = _INT_LIMITS[kind]
        r = self.rng.random()
        if r < 0.4:
            return self.rng.choice((lo, hi, 0, 1, min(hi, 2), max(lo, -1) if lo < 0 else 0))
        if r < 0.7:
            return self.rng.randint(max(lo, -1000), min(hi, 1000))
        return self.rng.randint(lo, hi)

    def _value(self, name: str, kind: str, length: int, msg_name: str):
        base = kind.split("[")[0]
        if base == "char" and name == "param_id" and self.param_ids is not None:
            return self.rng.choice(self.param_ids)[:16]
        if base == "char":
            n = length or 16
            r = self.rng.random()
            if r < 0.3:
                return self.rng.randbytes(n)
            if r < 0.6:
                return self.rng.choice([b"NI_FILT_HZ", b"COM_SIM_LOSS_ACT", b"GF_ACTION", b"NAV_DLL_ACT",
                                        b"MIS_TAKEOFF_ALT", b"SR_TRUTH", b"", b"\xff" * n, b"A" * n])[:n]
            return bytes(self.rng.choice(b"ABCDEFGHIJKLMNOPQRSTUVWXYZ_0123456789") for _ in range(n))
        if length:
            return [self._value(name, base, 0, msg_name) for _ in range(length)]
        if name in ("target_system",):
            return self.target[0] if self.rng.random() < 0.7 else self._int(base)
        if name in ("target_component",):
            return self.rng.choice((self.target[1], 0)) if self.rng.random() < 0.7 else self._int(base)
        if name == "command":
            return self.rng.choice(self.commands) if self.rng.random() < 0.85 else self._int(base)
        if base in ("float", "double"):
            if name == "param1" and self.rng.random() < 0.3:
                return float(self.rng.choice(MESSAGE_IDS))
            return self._float()
        return self._int(base)

    def ftp_payload(self) -> list[int]:
        """A FILE_TRANSFER_PROTOCOL payload: a header of a real opcode (mostly) with hostile session,
        size, offset and burst fields, and a served path, an escape or junk as its data."""
        r = self.rng
        data = r.choice(FTP_PATHS) if r.random() < 0.7 else r.randbytes(r.randrange(0, 240))
        size = r.choice((len(data), 0, 1, 239, 240, 255, r.randrange(256)))
        offset = r.choice((0, 1, 238, 239, 2048, 2**31, 2**32 - 1, r.randrange(2**32)))
        hdr = struct.pack("<HBBBBBBI", r.randrange(65536), r.choice((0, 1, 2, 255, r.randrange(256))),
                          r.choice(FTP_OPCODES) if r.random() < 0.9 else r.randrange(256), size,
                          r.randrange(256), r.randrange(2), r.randrange(256), offset)
        return list((hdr + data)[:251].ljust(251, b"\x00"))

    def message(self):
        """One message object with hostile field values."""
        cls = self.rng.choice(self.classes)
        kw = {}
        # (fieldtypes follow fieldnames; array_lengths follow the wire order, ordered_fieldnames)
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
        for name, kind in zip(cls.fieldnames, cls.fieldtypes):
            kw[name] = self._value(name, kind, lengths[name], cls.msgname)
        if cls.msgname == "FILE_TRANSFER_PROTOCOL" and self.rng.random() < 0.8:
            kw["payload"] = self.ftp_payload()
        if cls.msgname in ("COMMAND_LONG", "COMMAND_INT") and kw.get("command") in self.exclude:
            kw["command"] = self.rng.choice(self.commands)
        return cls(**kw)

    # --- frames -----------------------------------------------------------------------------
    def frame(self, msg) -> bytes:
        src = (self.rng.choice((255, 1, 2, 245, 0, 190)), self.rng.choice((190, 0, 1, 100, 158)))
        enc = dev.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
        enc.seq = self.rng.randrange(256)
        return bytes(msg.pack(enc, force_mavlink1=False))

    def _break(self, data: bytes) -> bytes:
        r = self.rng.randrange(7)
        b = bytearray(data)
        if r == 0 and len(b) > 1:
            return bytes(b[: self.rng.randrange(1, len(b))])  # truncated
        if r == 1:
            return bytes(b) + self.rng.randbytes(self.rng.randrange(1, 300))  # trailing junk
        if r == 2 and len(b) > 2:
            i = self.rng.randrange(len(b))
            b[i] ^= 1 << self.rng.randrange(8)  # bit flip (CRC usually catches it)
            return bytes(b)
        if r == 3 and len(b) > 2:
            b[-1] ^= 0xFF  # wrong CRC
            return bytes(b)
        if r == 4 and len(b) > 10:
            b[7:10] = self.rng.randbytes(3)  # unknown message id
            return bytes(b)
        if r == 5 and len(b) > 2:
            b[1] = 255  # length beyond the datagram
            return bytes(b)
        return bytes(b) * self.rng.randrange(2, 20)  # many frames in one datagram

    def datagram(self) -> bytes:
        """One datagram: a valid hostile frame, a broken one, or random bytes."""
        r = self.rng.random()
        if r < self.random_fraction:
            return self.rng.randbytes(self.rng.randrange(1, 600))
        data = self.frame(self.message())
        if r < self.random_fraction + self.broken_fraction:
            return self._break(data)
        return data
