"""MAVLink FTP server, read-only (design.md §6.2, §6.3; https://mavlink.io/en/services/ftp.html).

Serves a :class:`~autopilot.mavlink.ftp_files.FileTree` (the parameter set as
``@PARAM/param.pck``, the component metadata files) over FILE_TRANSFER_PROTOCOL:

* OpenFileRO -> ACK with the file size (4 bytes, ``size`` 4) in the session the client named
  (ArduPilot's rule, which MAVProxy relies on; QGroundControl reads the session from the ACK,
  so either way works). The file's bytes are fixed at open (a snapshot).
* ReadFile -> up to ``size`` bytes (1..239; 0 means 239, PX4's behaviour) at ``offset``;
  BurstReadFile -> the file from ``offset`` in packets of ``size`` bytes (1..239; 0 -> 239),
  at most :data:`BURST_PACKETS` per request, sequence numbers counting up from the request's
  + 1, the last one flagged ``burst_complete``; the client asks again at the next offset. At or
  past the end: NAK EOF.
* ListDirectory -> entries ``F<name>\\t<size>`` / ``D<name>`` (NUL-separated) from entry
  ``offset``, as many as fit; past the last: NAK EOF. CalcFileCRC32 -> the file's CRC32
  (:func:`~autopilot.mavlink.ftp_files.ftp_crc32`). TerminateSession, ResetSessions (this
  client's sessions), None (always ACKed).
* Writes (CreateFile, WriteFile, RemoveFile, CreateDirectory, RemoveDirectory, OpenFileWO,
  TruncateFile, Rename) -> NAK FileProtected; any other opcode -> NAK UnknownCommand; a
  missing file or directory -> NAK FileNotFound; a session not open -> NAK InvalidSession.

Retransmissions (the spec: "the drone must re-send its response if a request with the same
sequence number is received"): a request identical to the client's previous one gets the same
reply again, not a second execution, except a burst, which is re-sent (reading is idempotent).

Bounds (hostile input, design.md §6.3): at most :data:`SESSIONS_MAX` open sessions over all
clients and :data:`SESSIONS_PER_PEER` per peer address (NAK NoSessionsAvailable beyond;
sessions idle for :data:`SESSION_IDLE_S` wall seconds are closed first, and, when another
peer needs the room, those idle for :data:`CONTESTED_IDLE_S`: one client never locks another
out for more than that), the last reply kept for at most :data:`CLIENTS_MAX` clients, one burst at
most :data:`BURST_PACKETS` replies, offsets and sizes taken from their wire types and compared,
never used to allocate. A client is (address, system id, component id); replies go to it only,
``target_system/component`` set to its ids. Ticks on the wall clock (a transfer's timeouts are
the ground station's).
"""

from __future__ import annotations

import struct
from collections import OrderedDict
from dataclasses import dataclass

from autopilot.mavlink.ftp_files import FileTree, ftp_crc32
from autopilot.mavlink.ftp_protocol import MAX_DATA, Err, Op, Request, parse, reply_payload
from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink
from autopilot.params import packed
from autopilot.params.store import ParamStore

__all__ = ["FtpService", "ftp_files", "PARAM_FILE", "SESSIONS_MAX", "SESSION_IDLE_S", "CLIENTS_MAX",
           "BURST_PACKETS", "SESSIONS_PER_PEER", "CONTESTED_IDLE_S"]

SESSIONS_MAX = 4
SESSION_IDLE_S = 30.0
#: Sessions one peer address may hold (QGroundControl and MAVProxy use one at a time).
SESSIONS_PER_PEER = 2
#: Idle time after which another peer's session is closed when a new one needs its room [s wall].
CONTESTED_IDLE_S = 3.0
CLIENTS_MAX = 16
#: Replies per BurstReadFile request: 16 × 239 bytes, 3.8 kB, about three full UDP datagrams.
BURST_PACKETS = 16
#: The parameter set in ArduPilot's packed format (``?withdefaults=1`` adds the defaults).
PARAM_FILE = "@PARAM/param.pck"


def ftp_files(params: ParamStore) -> FileTree:
    """The served tree with the parameter set (:mod:`autopilot.params.packed`), values of the moment
    the file is opened; other services add their files."""
    files = FileTree()
    files.add(PARAM_FILE, lambda q: packed.encode(params, with_defaults=q.get("withdefaults") == "1"))
    return files


@dataclass
class _Session:
    data: bytes
    last_us: int


class FtpService:
    """The FTP server (module doc).

    Parameters
    ----------
    files : the file tree served.
    outbox : where replies go (to the requester only).
    sysid, compid : ours (requests for others are ignored).
    """

    def __init__(self, files: FileTree, outbox: Outbox, sysid: int, compid: int):
        self.files, self.outbox, self.sysid, self.compid = files, outbox, sysid, compid
        self.sessions: dict[tuple, _Session] = {}  # (client, session id) -> open file
        # client -> (its last request, the replies to it)
        self._last: OrderedDict[tuple, tuple[bytes, list[bytes]]] = OrderedDict()

    # --- Service ----------------------------------------------------------------------------
    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        if msg.get_type() != "FILE_TRANSFER_PROTOCOL":
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return False
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        client = (peer, *src)
        raw = bytes(bytearray(msg.payload))
        req = parse(raw)
        last = self._last.get(client)
        if last is not None and last[0] == raw and req.opcode != Op.BURST_READ_FILE:
            replies = last[1]  # a retransmission: the same answer again
        else:
            replies = self._execute(client, req, now_us)
            self._last[client] = (raw, replies)
            self._last.move_to_end(client)
            while len(self._last) > CLIENTS_MAX:
                self._last.popitem(last=False)
        for p in replies:
            self.outbox.reply(peer, mavlink.MAVLink_file_transfer_protocol_message(
                target_network=0, target_system=src[0], target_component=src[1], payload=list(p)))
        return True

    def tick(self, now_us: int) -> None:
        pass

    # --- operations -------------------------------------------------------------------------
    def _execute(self, client: tuple, req: Request, now_us: int) -> list[bytes]:
        op = req.opcode
        if op == Op.NONE:
            return [reply_payload(req, Op.ACK)]
        if op == Op.OPEN_FILE_RO:
            return [self._open(client, req, now_us)]
        if op == Op.READ_FILE:
            return [self._read(client, req, now_us)]
        if op == Op.BURST_READ_FILE:
            return self._burst(client, req, now_us)
        if op == Op.TERMINATE_SESSION:
            if self.sessions.pop((client, req.session), None) is None:
                return [_nak(req, Err.INVALID_SESSION)]
            return [reply_payload(req, Op.ACK)]
        if op == Op.RESET_SESSIONS:
            for key in [k for k in self.sessions if k[0] == client]:
                del self.sessions[key]
            return [reply_payload(req, Op.ACK)]
        if op == Op.LIST_DIRECTORY:
            return [self._list(req)]
        if op == Op.CALC_FILE_CRC32:
            data = self.files.read(req.path())
            if data is None:
                return [_nak(req, Err.FILE_NOT_FOUND)]
            return [reply_payload(req, Op.ACK, struct.pack("<I", ftp_crc32(data)))]
        if op in Op.WRITES:
            return [_nak(req, Err.FILE_PROTECTED)]
        return [_nak(req, Err.UNKNOWN_COMMAND)]

    def _open(self, client: tuple, req: Request, now_us: int) -> bytes:
        data = self.files.read(req.path())
        if data is None:
            return _nak(req, Err.FILE_NOT_FOUND)
        key = (client, req.session)
        if key not in self.sessions:
            self._expire(now_us)
            peer = client[0]
            if sum(k[0][0] == peer for k in self.sessions) >= SESSIONS_PER_PEER:
                return _nak(req, Err.NO_SESSIONS_AVAILABLE)
            if len(self.sessions) >= SESSIONS_MAX:
                self._reclaim(peer, now_us)
            if len(self.sessions) >= SESSIONS_MAX:
                return _nak(req, Err.NO_SESSIONS_AVAILABLE)
        self.sessions[key] = _Session(data, now_us)  # re-opening a session replaces its file
        return reply_payload(req, Op.ACK, struct.pack("<I", len(data)))

    def _session(self, client: tuple, req: Request, now_us: int) -> _Session | None:
        s = self.sessions.get((client, req.session))
        if s is not None:
            s.last_us = now_us
        return s

    def _read(self, client: tuple, req: Request, now_us: int) -> bytes:
        s = self._session(client, req, now_us)
        if s is None:
            return _nak(req, Err.INVALID_SESSION)
        if req.offset >= len(s.data):
            return _nak(req, Err.EOF)
        n = _chunk(req.size)
        return reply_payload(req, Op.ACK, s.data[req.offset:req.offset + n])

    def _burst(self, client: tuple, req: Request, now_us: int) -> list[bytes]:
        s = self._session(client, req, now_us)
        if s is None:
            return [_nak(req, Err.INVALID_SESSION)]
        size = len(s.data)
        if req.offset >= size:
            return [_nak(req, Err.EOF, burst_complete=True)]
        n = _chunk(req.size)
        out = []
        offset = req.offset
        for k in range(BURST_PACKETS):
            end = min(offset + n, size)
            last = end >= size or k == BURST_PACKETS - 1
            out.append(reply_payload(req, Op.ACK, s.data[offset:end], offset=offset, burst_complete=last,
                                     seq=req.seq + 1 + k))
            offset = end
            if last:
                break
        return out

    def _list(self, req: Request) -> bytes:
        entries = self.files.listing(req.path())
        if entries is None:
            return _nak(req, Err.FILE_NOT_FOUND)
        if req.offset >= len(entries):
            return _nak(req, Err.EOF)
        body = b""
        for kind, name, size in entries[req.offset:]:
            item = (f"F{name}\t{size}" if kind == "F" else f"D{name}").encode("ascii", "replace") + b"\x00"
            if len(body) + len(item) > MAX_DATA:
                break
            body += item
        return reply_payload(req, Op.ACK, body)

    def _reclaim(self, peer, now_us: int) -> None:
        """Room for ``peer``: close the least recently used session of another peer idle for
        CONTESTED_IDLE_S."""
        idle_us = int(CONTESTED_IDLE_S * 1e6)
        others = [(s.last_us, k) for k, s in self.sessions.items()
                  if k[0][0] != peer and now_us - s.last_us > idle_us]
        if others:
            del self.sessions[min(others)[1]]

    def _expire(self, now_us: int) -> None:
        idle_us = int(SESSION_IDLE_S * 1e6)
        for key in [k for k, s in self.sessions.items() if now_us - s.last_us > idle_us]:
            del self.sessions[key]


def _chunk(size: int) -> int:
    return MAX_DATA if size == 0 else min(size, MAX_DATA)


def _nak(req: Request, err: int, burst_complete: bool = False) -> bytes:
    return reply_payload(req, Op.NAK, bytes([err]), burst_complete=burst_complete)
