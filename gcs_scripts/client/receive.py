"""The flight-card client's receive path: telemetry decoded on first use (for speed).

A ground-station script reads the autopilot's whole telemetry (about 150 messages per second of
vehicle time with the default rates, many times that at ``--speed max``) but looks at few of
the fields. pymavlink decodes every message into an object and files it (``mavutil``'s
``post_message``); on this machine that was most of a script's CPU, on the same two cores as the
plant and the autopilot it competes with.

:class:`FastReceiver` reads the datagrams of a pymavlink UDP connection itself and splits their
MAVLink 2 frames. A frame of one of the high-rate telemetry streams (:data:`LAZY_TYPES`) is
checked (length, CRC with its CRC_EXTRA) and handed out as a :class:`LazyMessage`: type, ids,
sequence and ``time_boot_ms`` read from the frame, every other field decoded by pymavlink on
first access, into the same message pymavlink builds. Everything else (commands' answers,
parameters, missions, HEARTBEAT, STATUSTEXT, MAVLink 1, signed frames) goes through pymavlink
as before, ``post_message`` included, so ``conn.messages`` and the connection's state stay what
pymavlink keeps for those; the lazy frames still count in its sequence-loss accounting. A frame
with a bad CRC is dropped (pymavlink reports it as BAD_DATA, which the client drops too).
"""

from __future__ import annotations

import re
import select
import struct
from collections import deque

from fastcrc import crc16
from pymavlink import mavutil

mavlink = mavutil.mavlink

__all__ = ["LAZY_TYPES", "FastReceiver", "LazyMessage"]

#: The telemetry streams handed out undecoded (autopilot.mavlink.telemetry's streams).
LAZY_TYPES = frozenset({
    "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
    "POSITION_TARGET_LOCAL_NED", "SERVO_OUTPUT_RAW", "ACTUATOR_OUTPUT_STATUS", "ESTIMATOR_STATUS",
    "NAMED_VALUE_FLOAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "HOME_POSITION", "CURRENT_MODE",
    "HIL_STATE_QUATERNION", "ALTITUDE", "VFR_HUD", "ODOMETRY", "BATTERY_STATUS", "SYSTEM_TIME",
})

_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id lo16, id hi8
_U32 = struct.Struct("<I")
_OVERHEAD = 12  # 10 header + 2 checksum
_TOKEN = re.compile(r"(\d*)([a-zA-Z?])")


class _Spec:
    """What the lazy path needs of one message class: its type name, CRC_EXTRA, and where in
    the payload its ``time_boot_ms`` is (None: it has none)."""

    __slots__ = ("type", "crc_extra", "tbm_offset")

    def __init__(self, cls):
        self.type = cls.msgname
        self.crc_extra = bytes([cls.crc_extra])
        self.tbm_offset = None
        if "time_boot_ms" in cls.ordered_fieldnames:
            pos = cls.ordered_fieldnames.index("time_boot_ms")
            tokens = _TOKEN.findall(cls.unpacker.format.lstrip("<"))
            self.tbm_offset = struct.calcsize("<" + "".join(n + c for n, c in tokens[:pos]))


_SPECS = {cls.id: _Spec(cls) for cls in mavlink.mavlink_map.values() if cls.msgname in LAZY_TYPES}


class LazyMessage:
    """A received message whose fields are decoded on first access (module doc).

    ``get_type()``, ``get_msgId()``, ``get_srcSystem()``, ``get_srcComponent()``, ``get_seq()``
    and ``time_boot_ms`` come from the frame; any other attribute is the decoded pymavlink
    message's (``decoded()`` returns that message)."""

    __slots__ = ("_mav", "_frame", "_msg", "_id", "_type", "_sys", "_comp", "_seq", "_tbm")

    def __init__(self, mav, frame: bytes, msg_id: int, spec: _Spec, seq: int, sysid: int, compid: int):
        self._mav, self._frame, self._msg = mav, frame, None
        self._id, self._type, self._seq, self._sys, self._comp = msg_id, spec.type, seq, sysid, compid
        self._tbm = None
        if spec.tbm_offset is not None:
            body = frame[10:-2]
            end = spec.tbm_offset + 4
            if len(body) < end:  # MAVLink 2 trims trailing zero bytes
                body = body + bytes(end - len(body))
            self._tbm = _U32.unpack_from(body, spec.tbm_offset)[0]

    def get_type(self) -> str:
        return self._type

    def get_msgId(self) -> int:  # noqa: N802 (pymavlink's name)
        return self._id

    def get_srcSystem(self) -> int:  # noqa: N802
        return self._sys

    def get_srcComponent(self) -> int:  # noqa: N802
        return self._comp

    def get_seq(self) -> int:
        return self._seq

    @property
    def time_boot_ms(self) -> int:
        if self._tbm is None:
            raise AttributeError(f"{self._type} has no time_boot_ms")
        return self._tbm

    def decoded(self):
        """The pymavlink message of this frame (decoded once)."""
        if self._msg is None:
            self._msg = self._mav.decode(bytearray(self._frame))
        return self._msg

    def __getattr__(self, name: str):
        if name.startswith("__") or name == "time_boot_ms":  # (the property raised: not a field)
            raise AttributeError(name)
        return getattr(self.decoded(), name)

    def __str__(self) -> str:
        return str(self.decoded())

    def __repr__(self) -> str:
        return repr(self.decoded())

    def __eq__(self, other) -> bool:
        other = other.decoded() if isinstance(other, LazyMessage) else other
        return self.decoded() == other

    __hash__ = None


class FastReceiver:
    """Messages from a pymavlink UDP connection, telemetry lazily (module doc)."""

    def __init__(self, conn):
        self.conn = conn
        self.mav = conn.mav
        self.pending: deque = deque()
        self.bad_frames = 0

    @staticmethod
    def usable(conn) -> bool:
        """A UDP connection without message signing (signed links take pymavlink's path)."""
        mav = getattr(conn, "mav", None)
        signing = getattr(mav, "signing", None)
        return (isinstance(conn, mavutil.mavudp) and mav is not None
                and not (signing is not None and signing.secret_key is not None))

    def recv(self, timeout_s: float):
        """The next message, waiting up to ``timeout_s`` wall seconds for a datagram; None if none."""
        if not self.pending:
            data = self.conn.recv()
            if not data and timeout_s > 0:
                ready, _, _ = select.select([self.conn.port], [], [], timeout_s)
                if ready:
                    data = self.conn.recv()
            if data:
                self.parse(bytes(data))
        return self.pending.popleft() if self.pending else None

    def backlog(self) -> bool:
        """Messages split off a datagram and not yet handed out."""
        return bool(self.pending)

    def parse(self, data: bytes) -> None:
        """Split one datagram into :attr:`pending` (lazy telemetry; the rest through pymavlink)."""
        i, n = 0, len(data)
        while i < n:
            if n - i < _OVERHEAD or data[i] != mavlink.PROTOCOL_MARKER_V2 or data[i + 2] != 0:
                self._slow(data[i:])  # MAVLink 1, signed, or not a frame start: pymavlink's parser
                return
            _, plen, _, _, seq, sysid, compid, lo, hi = _HEADER.unpack_from(data, i)
            end = i + _OVERHEAD + plen
            msg_id = lo | (hi << 16)
            spec = _SPECS.get(msg_id)
            if spec is None or end > n:
                self._slow(data[i:end] if end <= n else data[i:])
                if end > n:
                    return
                i = end
                continue
            crc = data[end - 2] | (data[end - 1] << 8)
            if crc16.mcrf4xx(spec.crc_extra, crc16.mcrf4xx(data[i + 1:end - 2])) != crc:
                self.bad_frames += 1
                i = end
                continue
            self._count(sysid, compid, seq)
            self.pending.append(LazyMessage(self.mav, data[i:end], msg_id, spec, seq, sysid, compid))
            i = end

    def _count(self, sysid: int, compid: int, seq: int) -> None:
        """pymavlink's sequence bookkeeping (``mavfile.post_message``) for a lazy frame."""
        conn = self.conn
        src = (sysid, compid)
        last = conn.last_seq.get(src)
        if last is not None:
            conn.mav_loss += (seq - (last + 1)) % 256
        conn.last_seq[src] = seq
        conn.mav_count += 1

    def _slow(self, chunk: bytes) -> None:
        try:
            msgs = self.mav.parse_buffer(chunk) or []
        except Exception:  # pymavlink raises assorted errors on garbage
            self.bad_frames += 1
            return
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad_frames += 1
                continue
            self.conn.post_message(m)
            self.pending.append(m)
