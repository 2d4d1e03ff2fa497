"""ULog encoder: PX4's log format (docs.px4.io, "ULog File Format"), design.md §6.4.

Pure: functions and small classes that turn values into the bytes of one ULog message; no files,
no clocks. Little endian, packed (no alignment padding), as the format requires.

File layout this module produces (:class:`autopilot.flightlog.logger.FlightLogger` writes it)::

    header        "ULog" 0x01 0x12 0x35, version 1, uint64 start timestamp [µs]
    definitions   'B' flag bits (first, all zero: no appended data, nothing incompatible)
                  'I' info (sys_name, ver_sw, ...), 'F' formats, 'P' initial parameters
    data          'A' add_logged (one subscription per topic, multi_id 0),
                  'D' data, 'L' logged strings, 'P' changed parameters, 'S' sync

Every format's first field is ``uint64_t timestamp`` [µs]: the vehicle clock (the HIL_SENSOR
``time_usec`` of the step), as PX4 stamps with its boot-relative hrt clock.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["MAGIC", "VERSION", "SYNC_MAGIC", "Topic", "file_header", "flag_bits", "format_message",
           "info", "parameter", "add_logged", "logging", "sync", "dropout", "MAX_MSG_SIZE"]

MAGIC = b"ULog\x01\x12\x35"
VERSION = 1
SYNC_MAGIC = bytes((0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12))
#: Largest payload a message header can announce (uint16 msg_size).
MAX_MSG_SIZE = 0xFFFF

#: ULog type name -> struct code.
TYPE_CODES = {"int8_t": "b", "uint8_t": "B", "int16_t": "h", "uint16_t": "H", "int32_t": "i",
              "uint32_t": "I", "int64_t": "q", "uint64_t": "Q", "float": "f", "double": "d",
              "bool": "?", "char": "c"}

_HEADER = struct.Struct("<HB")  # msg_size, msg_type


def _message(kind: str, payload: bytes) -> bytes:
    if len(payload) > MAX_MSG_SIZE:
        raise ValueError(f"ULog message {kind!r} of {len(payload)} bytes is over {MAX_MSG_SIZE}")
    return _HEADER.pack(len(payload), ord(kind)) + payload


def file_header(timestamp_us: int) -> bytes:
    """The 16-byte file header: magic, version, start timestamp [µs]."""
    return MAGIC + bytes((VERSION,)) + struct.pack("<Q", int(timestamp_us))


def flag_bits() -> bytes:
    """'B': compat_flags[8], incompat_flags[8] (all zero), appended_offsets[3] (none)."""
    return _message("B", bytes(16) + struct.pack("<3Q", 0, 0, 0))


@dataclass(frozen=True)
class Topic:
    """One logged topic: its name and fields after the leading ``uint64_t timestamp``.

    ``fields`` are (type, name, count) with count 0 for a scalar, n for an array ``type[n]``.
    :attr:`packer` packs a whole 'D' message: (msg_size, 'D', msg_id, timestamp, *values).
    """

    name: str
    fields: tuple[tuple[str, str, int], ...]

    def __post_init__(self):
        for typ, _, count in self.fields:
            if typ not in TYPE_CODES or count < 0:
                raise ValueError(f"{self.name}: bad field type {typ}[{count}]")

    @property
    def format_text(self) -> str:
        parts = ["uint64_t timestamp"] + [f"{t}[{n}] {f}" if n else f"{t} {f}" for t, f, n in self.fields]
        return f"{self.name}:" + "".join(p + ";" for p in parts)

    @property
    def value_count(self) -> int:
        return sum(n or 1 for _, _, n in self.fields)

    def packer(self) -> tuple[struct.Struct, int]:
        """(the Struct of a whole data message, its msg_size)."""
        body = "".join(TYPE_CODES[t] * (n or 1) for t, _, n in self.fields)
        s = struct.Struct("<HBHQ" + body)
        return s, s.size - _HEADER.size


def format_message(topic: Topic) -> bytes:
    """'F': ``name:type field;...`` (without a terminating NUL)."""
    return _message("F", topic.format_text.encode("ascii"))


def _typed(key: str, value) -> bytes:
    """The key_len/key/value body shared by 'I' and 'P': ``type name`` then the value's bytes."""
    if isinstance(value, str):
        raw = value.encode("utf-8")
        head = f"char[{len(raw)}] {key}"
    elif isinstance(value, bool) or isinstance(value, int):
        raw = struct.pack("<i", int(value))
        head = f"int32_t {key}"
    else:
        raw = struct.pack("<f", float(value))
        head = f"float {key}"
    h = head.encode("ascii")
    if len(h) > 255:
        raise ValueError(f"ULog key too long: {key!r}")
    return bytes((len(h),)) + h + raw


def info(key: str, value) -> bytes:
    """'I': one key/value (str as ``char[n]``, int as ``int32_t``, float as ``float``)."""
    return _message("I", _typed(key, value))


def parameter(name: str, value: float, is_int: bool = False) -> bytes:
    """'P': a parameter (``int32_t`` or ``float``); in the data section, a changed parameter."""
    return _message("P", _typed(name, int(value) if is_int else float(value)))


def add_logged(msg_id: int, name: str, multi_id: int = 0) -> bytes:
    """'A': subscribe ``msg_id`` to the format ``name``."""
    return _message("A", struct.pack("<BH", multi_id, msg_id) + name.encode("ascii"))


def logging(level: int, timestamp_us: int, text: str) -> bytes:
    """'L': a logged string. ``level`` 0-7 is MAVLink's severity (EMERGENCY ... DEBUG), stored as
    the ASCII digit, as PX4 and pyulog do ('0' emergency ... '7' debug)."""
    lvl = ord("0") + min(max(int(level), 0), 7)
    return _message("L", struct.pack("<BQ", lvl, int(timestamp_us)) + text.encode("utf-8", "replace"))


def sync() -> bytes:
    """'S': the sync magic, a resynchronisation point for a reader of a damaged file."""
    return _message("S", SYNC_MAGIC)


def dropout(duration_ms: int) -> bytes:
    """'O': data lost for ``duration_ms``."""
    return _message("O", struct.pack("<H", min(max(int(duration_ms), 0), 0xFFFF)))
