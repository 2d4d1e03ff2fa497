"""MAVLink FTP payload codec: the 12-byte header, opcodes, error codes (design.md §6.2).

mavlink.io "File Transfer Protocol": every request and reply travels in the 251-byte ``payload``
of FILE_TRANSFER_PROTOCOL (msg 110) as a little-endian header
``seq:u16 session:u8 opcode:u8 size:u8 req_opcode:u8 burst_complete:u8 padding:u8 offset:u32``
followed by up to 239 data bytes, ``size`` of which are meaningful. A reply carries the request's
sequence number + 1, its session, ``req_opcode`` = the request's opcode and ``opcode`` ACK (128)
or NAK (129); a NAK's data is the error code (and, for FailErrno, the errno). Pure functions:
:func:`parse` never raises on any 251 bytes a peer sends (a ``size`` beyond the data is capped).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

__all__ = ["Op", "Err", "Request", "parse", "reply_payload", "HEADER_LEN", "MAX_DATA", "PAYLOAD_LEN"]

HEADER_LEN = 12
PAYLOAD_LEN = 251  # FILE_TRANSFER_PROTOCOL.payload
MAX_DATA = PAYLOAD_LEN - HEADER_LEN  # 239
_HEADER = struct.Struct("<HBBBBBBI")


class Op:
    """Opcodes (mavlink.io FTP "Opcodes")."""

    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129

    #: The operations that would change the file system: refused (read-only server).
    WRITES = frozenset({6, 7, 8, 9, 10, 11, 12, 13})


class Err:
    """NAK error codes (mavlink.io FTP "NAK Error Information", MAV_FTP_ERR)."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    EOF = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


@dataclass(frozen=True)
class Request:
    """A decoded request header and its meaningful data bytes."""

    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    def path(self) -> str:
        """The data as a path: ASCII up to the first NUL (a non-ASCII byte becomes U+FFFD, which
        names no file)."""
        return self.data.split(b"\x00", 1)[0].decode("ascii", errors="replace")


def parse(payload) -> Request:
    """The request in a FILE_TRANSFER_PROTOCOL ``payload`` (bytes or a list of ints; shorter
    than 251 bytes is zero-filled, as MAVLink 2 trims trailing zeros)."""
    raw = bytes(bytearray(payload))[:PAYLOAD_LEN].ljust(PAYLOAD_LEN, b"\x00")
    seq, session, opcode, size, req_opcode, burst, _pad, offset = _HEADER.unpack_from(raw)
    data = raw[HEADER_LEN:HEADER_LEN + min(size, MAX_DATA)]
    return Request(seq, session, opcode, size, req_opcode, burst, offset, data)


def reply_payload(req: Request, opcode: int, data: bytes = b"", *, offset: int | None = None,
                  burst_complete: bool = False, seq: int | None = None) -> bytes:
    """A 251-byte reply to ``req``: sequence ``req.seq + 1`` (or ``seq``), its session and
    opcode, ``data`` (at most 239 bytes), ``offset`` (default the request's)."""
    data = bytes(data[:MAX_DATA])
    hdr = _HEADER.pack((req.seq + 1) % 65536 if seq is None else seq % 65536, req.session, opcode, len(data),
                       req.opcode, 1 if burst_complete else 0, 0,
                       (req.offset if offset is None else offset) & 0xFFFFFFFF)
    return (hdr + data).ljust(PAYLOAD_LEN, b"\x00")
