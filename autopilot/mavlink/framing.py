"""The MAVLink 2 wire: frames built and parsed by hand, pymavlink's parser behind them.

Pure (no sockets, no clocks); both ends of the simulator link and the ground-station links
use it, :mod:`autopilot.mavlink.hil_codec` for the HIL messages, :mod:`autopilot.mavlink.gcs_link`
for the offboard setpoints:

* :func:`frame` / :func:`pack_payload` frame a payload as pymavlink's ``MAVLink_message._pack``
  does for an unsigned link (trailing zero bytes trimmed, at least one kept; CRC with the
  message's CRC_EXTRA), byte for byte, at a fraction of its cost; :func:`pack` is pymavlink's
  own packing with the sequence bookkeeping.
* :class:`WireParser` checks and unpacks unsigned MAVLink 2 frames of the messages it has a
  plan for (:func:`fast_specs`) into the pymavlink message objects pymavlink would build, or
  into raw payload tuples; anything else goes through :func:`parse_datagram` (pymavlink).
* :func:`parse_hostport`: the ``HOST:PORT`` of a UDP endpoint on a command line.
"""

from __future__ import annotations

import struct

from fastcrc import crc16
from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "frame",
    "pack_payload",
    "DialectMessage",
    "new_parser",
    "pack",
    "parse_datagram",
    "WireParser",
    "fast_specs",
    "payload_fields",
    "message_from_fields",
    "SIM_LINK_MESSAGES",
    "parse_hostport",
]

_V2_HEADER = struct.Struct("<BBBBBBBHB")  # magic, len, incompat, compat, seq, sys, comp, id lo16, id hi8
_CRC_STRUCT = struct.Struct("<H")
_MAGIC_V2 = mavlink.PROTOCOL_MARKER_V2
_V2_OVERHEAD = 12  # 10 header + 2 checksum
_Header = mavlink.MAVLink_header
_new_header = object.__new__  # a bare MAVLink_header, filled with what its __init__ sets


# --- building frames ----------------------------------------------------------------------

def frame(body: bytes, msg_id: int, crc_extra: int, seq: int, sysid: int, compid: int) -> bytes:
    """The unsigned MAVLink 2 frame of a trimmed payload ``body``: what ``msg.pack(mav)`` returns
    for a non-signing ``mav`` with that sequence number and identity."""
    head = _V2_HEADER.pack(_MAGIC_V2, len(body), 0, 0, seq, sysid, compid, msg_id & 0xFFFF, msg_id >> 16)
    crc = crc16.mcrf4xx(bytes((crc_extra,)), crc16.mcrf4xx(head[1:] + body))  # header (magic excluded), body
    return head + body + _CRC_STRUCT.pack(crc)


class DialectMessage(mavlink.MAVLink_message):
    """Base of a message class written as pymavlink's generator writes one, for a message the
    installed dialect lacks (ESC_STATUS, COMPONENT_METADATA). A subclass sets the generator's
    class attributes (``id``, ``msgname``, ``fieldnames``, ``ordered_fieldnames``, ``fieldtypes``,
    ``orders``, ``lengths``, ``array_lengths``, ``crc_extra``, ``unpacker``, ``instance_field``,
    ``instance_offset``, ...) and ``pack``; ``__init__`` takes the fields in ``fieldnames``
    order, as pymavlink's parser calls it."""

    def __init__(self, *values):
        cls = type(self)
        mavlink.MAVLink_message.__init__(self, cls.id, cls.msgname)
        self._fieldnames = cls.fieldnames
        self._instance_field = cls.instance_field
        self._instance_offset = cls.instance_offset
        for name, value in zip(cls.fieldnames, values, strict=True):
            setattr(self, name, value)


def pack_payload(mav: mavlink.MAVLink, msg_id: int, crc_extra: int, payload: bytes) -> bytes:
    """The unsigned MAVLink 2 frame of a full ``payload`` from ``mav``'s identity, as pymavlink's
    ``_pack`` builds it (trailing zero bytes trimmed, at least one kept); advances ``mav.seq`` as
    :func:`pack`."""
    seq = mav.seq
    mav.seq = (seq + 1) % 256
    return frame(payload.rstrip(b"\x00") or payload[:1], msg_id, crc_extra, seq, mav.srcSystem,
                 mav.srcComponent)


def new_parser(sysid: int, compid: int) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/parser with robust parsing (bad bytes become bad-data messages)."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.robust_parsing = True
    return mav


def pack(mav: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> bytes:
    """Serialise ``msg`` as MAVLink 2 from ``mav``'s identity, advancing its sequence number."""
    buf = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf


# --- parsing ------------------------------------------------------------------------------

def parse_datagram(mav: mavlink.MAVLink, data: bytes) -> tuple[list[mavlink.MAVLink_message], int]:
    """Parse one UDP datagram into (messages, number of bad or truncated pieces).

    Each datagram is parsed on its own: leftover bytes (a truncated packet) are counted as
    bad and dropped, so one malformed datagram never corrupts the next.
    """
    good: list[mavlink.MAVLink_message] = []
    bad = 0
    try:
        msgs = mav.parse_buffer(data) or []
    except Exception:  # noqa: BLE001 - pymavlink raises assorted errors on garbage
        msgs = []
        bad += 1
    for m in msgs:
        if isinstance(m, mavlink.MAVLink_bad_data):
            bad += 1
        else:
            good.append(m)
    if mav.buf_len() > 0:
        bad += 1
    mav.buf = bytearray()
    mav.buf_index = 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
    return good, bad


class _FastSpec:
    """Pre-computed decoding plan of one message type (pymavlink's field order and arrays)."""

    __slots__ = ("cls", "crc_extra", "unpacker", "size", "plan", "flat", "names", "base")

    def __init__(self, cls) -> None:
        self.cls = cls
        self.crc_extra = bytes([cls.crc_extra])
        self.unpacker = cls.unpacker
        self.size = cls.unpacker.size
        starts = [sum(cls.lengths[:k]) for k in range(len(cls.lengths))]
        self.plan = [(starts[o], cls.lengths[o]) for o in cls.orders]
        self.flat = all(n == 1 for n in cls.lengths) and list(cls.orders) == list(range(len(cls.orders)))
        # what the generated __init__ leaves in an instance besides its fields (built once from a
        # prototype): :meth:`build` fills a bare instance with it and the fields, as __init__ would
        self.names = tuple(cls.fieldnames)
        proto = cls(*[[0] * n if n > 1 else 0 for n in (cls.lengths[o] for o in cls.orders)])
        self.base = {k: v for k, v in vars(proto).items() if k not in self.names and k != "_header"}

    def build(self, values) -> mavlink.MAVLink_message:
        """``cls(*values)`` without running the constructor's Python (the same instance dict; the
        caller sets ``_header``, ``_msgbuf``, ``_payload`` and ``_crc``)."""
        m = self.cls.__new__(self.cls)
        d = m.__dict__
        d.update(self.base)
        d.update(zip(self.names, values))
        return m


#: The simulator-link messages (and HEARTBEAT): :class:`WireParser`'s plans by default.
SIM_LINK_MESSAGES = (
    mavlink.MAVLink_hil_sensor_message, mavlink.MAVLink_hil_state_quaternion_message,
    mavlink.MAVLink_vision_position_estimate_message, mavlink.MAVLink_hil_gps_message,
    mavlink.MAVLink_hil_actuator_controls_message, mavlink.MAVLink_heartbeat_message,
    mavlink.MAVLink_odometry_message)


def fast_specs(classes) -> dict:
    """The :class:`WireParser` plans of some pymavlink message classes (numeric fields only: char
    arrays need pymavlink's string handling), by message id."""
    return {c.id: _FastSpec(c) for c in classes}


_SIM_LINK_SPECS = fast_specs(SIM_LINK_MESSAGES)


def payload_fields(msg: mavlink.MAVLink_message) -> tuple:
    """The fields of ``msg`` as :class:`WireParser` gives them for ``raw_ids``: in wire order
    (pymavlink's ``ordered_fieldnames``), arrays flattened."""
    out: list = []
    for name in msg.ordered_fieldnames:
        v = getattr(msg, name)
        if isinstance(v, (list, tuple)):
            out.extend(v)
        else:
            out.append(v)
    return tuple(out)


def message_from_fields(cls, fields: tuple) -> mavlink.MAVLink_message:
    """The inverse of :func:`payload_fields`: ``cls(...)`` from its fields in wire order, arrays
    flattened (regrouped into the constructor's order and lists)."""
    spec = _SIM_LINK_SPECS.get(cls.id)
    if spec is None or spec.cls is not cls:
        spec = _FastSpec(cls)
    return cls(*[fields[s] if k == 1 else list(fields[s:s + k]) for s, k in spec.plan])


class WireParser:
    """MAVLink 2 datagram parser with a fast path for some messages.

    Unsigned MAVLink 2 frames of the messages in ``specs`` (default: :data:`SIM_LINK_MESSAGES`)
    are checked (length, CRC with the message's CRC_EXTRA) and unpacked here, into the same
    pymavlink message objects pymavlink would build, at a fraction of its cost; anything else
    (MAVLink 1, signed frames, other messages, garbage) goes through :func:`parse_datagram`.
    """

    def __init__(self, mav: mavlink.MAVLink, raw_ids: frozenset[int] = frozenset(),
                 specs: dict | None = None, with_source: bool = False) -> None:
        self.mav = mav
        self.raw_ids = raw_ids
        self.with_source = with_source
        self.specs = _SIM_LINK_SPECS if specs is None else specs  # message id -> plan (see fast_specs)

    def parse(self, data: bytes) -> tuple[list, int]:
        """One UDP datagram -> (messages, number of bad pieces), as :func:`parse_datagram`.

        Messages whose id is in ``raw_ids`` come as ``(msg_id, payload_tuple)`` (the struct fields in
        wire order, arrays flattened) instead of message objects (the ``*_raw`` decoders of
        :mod:`autopilot.mavlink.hil_codec` take those); with ``with_source`` as
        ``(msg_id, payload_tuple, sysid, compid)`` (the sender's identity, for pinning a peer).
        """
        out: list = []
        raw_ids = self.raw_ids
        specs = self.specs
        bad = 0
        i, n = 0, len(data)
        while i < n:
            if n - i < _V2_OVERHEAD or data[i] != _MAGIC_V2 or data[i + 2] != 0:
                msgs, b = parse_datagram(self.mav, data[i:])
                return out + msgs, bad + b
            _, plen, _, compat, seq, sysid, compid, lo, hi = _V2_HEADER.unpack_from(data, i)
            end = i + _V2_OVERHEAD + plen
            msg_id = lo | (hi << 16)
            spec = specs.get(msg_id)
            if end > n or spec is None or plen > spec.size:
                msgs, b = parse_datagram(self.mav, data[i:min(end, n)] if spec is None else data[i:])
                out += msgs
                bad += b
                if end > n or spec is not None:
                    return out, bad
                i = end
                continue
            crc = data[end - 2] | (data[end - 1] << 8)
            if crc16.mcrf4xx(spec.crc_extra, crc16.mcrf4xx(data[i + 1:end - 2])) != crc:
                bad += 1
                i = end
                continue
            if plen == spec.size:
                t = spec.unpacker.unpack_from(data, i + 10)
            else:  # MAVLink 2 trims trailing zero bytes
                t = spec.unpacker.unpack(data[i + 10:end - 2] + bytes(spec.size - plen))
            if msg_id in raw_ids:
                out.append((msg_id, t, sysid, compid) if self.with_source else (msg_id, t))
                i = end
                continue
            m = spec.build(t if spec.flat else [t[s] if k == 1 else list(t[s:s + k]) for s, k in spec.plan])
            buf = bytearray(data[i:end])
            d = m.__dict__
            d["_msgbuf"] = buf
            d["_payload"] = buf[6:-2]
            d["_crc"] = crc
            h = _new_header(_Header)
            h.__dict__.update(mlen=plen, seq=seq, srcSystem=sysid, srcComponent=compid, msgId=msg_id,
                              incompat_flags=0, compat_flags=compat)
            d["_header"] = h
            out.append(m)
            i = end
        return out, bad


# --- endpoints ----------------------------------------------------------------------------

def parse_hostport(text: str, default_host: str | None) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port), port 1-65535; ValueError with a readable message otherwise.

    With a ``default_host``, ``PORT`` and ``:PORT`` mean that host; without one the host is
    required. Each caller passes its own default.
    """
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "", text
    if not host:
        if default_host is None:
            raise ValueError(f"expected HOST:PORT, got {text!r}")
        host = default_host
    try:
        p = int(port)
    except ValueError:
        raise ValueError(f"expected HOST:PORT, got {text!r}") from None
    if not 0 < p < 65536:
        raise ValueError(f"port out of range in {text!r}")
    return host, p
