"""MAVLink FTP server: every read operation per mavlink.io's FTP page, writes refused, bounds held."""

from __future__ import annotations

import struct
import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vehicle_sim import SYSID, wire

from autopilot.mavlink import ftp_service
from autopilot.mavlink.ftp_files import FileTree, ftp_crc32
from autopilot.mavlink.ftp_protocol import MAX_DATA, Err, Op, parse
from autopilot.mavlink.ftp_service import (
    BURST_PACKETS,
    CONTESTED_IDLE_S,
    SESSIONS_MAX,
    SESSIONS_PER_PEER,
    FtpService,
)
from autopilot.mavlink.service import Outbox, mavlink

BIG = bytes(range(256)) * 20  # 5120 bytes: several bursts
SMALL = b"hello, ground station"


def header(seq, session, opcode, size=0, offset=0, data=b"", req_opcode=0):
    raw = struct.pack("<HBBBBBBI", seq, session, opcode, size, req_opcode, 0, 0, offset) + data
    return list(raw.ljust(251, b"\x00"))


class Client:
    """A ground station's FTP client, in process: requests through pymavlink framing, replies parsed."""

    def __init__(self, svc: FtpService, peer=("127.0.0.1", 14550), src=(255, 190)):
        self.svc, self.peer, self.src, self.seq = svc, peer, src, 0

    def raw(self, payload, target=(SYSID, 1)):
        msg = mavlink.MAVLink_file_transfer_protocol_message(0, target[0], target[1], payload)
        assert self.svc.handle(wire(msg, self.src), self.peer, 0) or target[0] not in (0, SYSID)
        out = []
        for peer, m in self.svc.outbox.drain():
            assert peer == self.peer and (m.target_system, m.target_component) == self.src
            out.append(parse(wire(m, (SYSID, 1)).payload))
        return out

    def op(self, opcode, session=0, size=0, offset=0, data=b"", seq=None):
        seq = self.seq if seq is None else seq
        self.seq = seq + 1
        return self.raw(header(seq, session, opcode, size or len(data), offset, data))


@pytest.fixture
def svc():
    files = FileTree()
    files.add("big.bin", lambda q: BIG)
    files.add("dir/small.txt", lambda q: SMALL + q.get("x", "").encode())
    return FtpService(files, Outbox(), SYSID, 1)


def nak(reply, err):
    return reply.opcode == Op.NAK and reply.data[:1] == bytes([err])


def test_open_read_terminate_per_spec(svc):
    c = Client(svc)
    (r,) = c.op(Op.OPEN_FILE_RO, session=7, data=b"/dir/small.txt")
    assert r.opcode == Op.ACK and r.req_opcode == Op.OPEN_FILE_RO and r.seq == 1 and r.session == 7
    assert r.size == 4 and struct.unpack("<I", r.data)[0] == len(SMALL)
    (r,) = c.op(Op.READ_FILE, session=7, size=5, offset=7)
    assert r.opcode == Op.ACK and r.data == SMALL[7:12] and r.offset == 7 and r.seq == c.seq
    (r,) = c.op(Op.READ_FILE, session=7, offset=len(SMALL))
    assert nak(r, Err.EOF)
    (r,) = c.op(Op.TERMINATE_SESSION, session=7)
    assert r.opcode == Op.ACK
    (r,) = c.op(Op.READ_FILE, session=7)
    assert nak(r, Err.INVALID_SESSION)


def test_burst_read_returns_the_whole_file_in_bursts_ending_in_eof(svc):
    c = Client(svc)
    c.op(Op.OPEN_FILE_RO, session=1, data=b"big.bin")
    got, offset, bursts = bytearray(), 0, 0
    while True:
        replies = c.op(Op.BURST_READ_FILE, session=1, size=200, offset=offset)
        if nak(replies[0], Err.EOF):
            break
        bursts += 1
        assert len(replies) <= BURST_PACKETS
        assert [r.seq for r in replies] == [c.seq + k for k in range(len(replies))]
        assert [r.burst_complete for r in replies] == [0] * (len(replies) - 1) + [1]
        for r in replies:
            assert r.offset == len(got) and 0 < len(r.data) <= 200
            got += r.data
        offset = len(got)
    assert bytes(got) == BIG and bursts == -(-len(BIG) // (200 * BURST_PACKETS))


def test_list_directory_and_crc(svc):
    c = Client(svc)
    (r,) = c.op(Op.LIST_DIRECTORY, data=b"/")
    assert r.opcode == Op.ACK and r.data.split(b"\x00")[:-1] == [b"Fbig.bin\t5120", b"Ddir"]
    (r,) = c.op(Op.LIST_DIRECTORY, offset=2, data=b"/")
    assert nak(r, Err.EOF)
    (r,) = c.op(Op.LIST_DIRECTORY, data=b"nowhere")
    assert nak(r, Err.FILE_NOT_FOUND)
    (r,) = c.op(Op.CALC_FILE_CRC32, data=b"big.bin")
    assert struct.unpack("<I", r.data)[0] == ftp_crc32(BIG) != zlib.crc32(BIG)


def test_ftp_crc32_is_the_zero_seed_crc_px4_and_ardupilot_report():
    def reference(data):  # bitwise: reflected 0xEDB88320, seed 0, no final inversion
        crc = 0
        for b in data:
            crc ^= b
            for _ in range(8):
                crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
        return crc
    for data in (b"", b"a", SMALL, BIG[:999]):
        assert ftp_crc32(data) == reference(data)


def test_writes_are_refused_as_write_protected_and_unknown_opcodes_as_unknown(svc):
    c = Client(svc)
    for op in sorted(Op.WRITES):
        (r,) = c.op(op, data=b"big.bin")
        assert nak(r, Err.FILE_PROTECTED), op
    for op in (16, 99, Op.ACK, Op.NAK, 255):
        (r,) = c.op(op)
        assert nak(r, Err.UNKNOWN_COMMAND), op
    (r,) = c.op(Op.NONE)
    assert r.opcode == Op.ACK


def test_missing_files_and_escapes_are_not_found(svc):
    c = Client(svc)
    for path in (b"nope", b"../big.bin", b"dir/../big.bin", b"", b"\xff\xfe", b"dir"):
        (r,) = c.op(Op.OPEN_FILE_RO, data=path)
        assert nak(r, Err.FILE_NOT_FOUND), path


def test_a_repeated_request_gets_the_same_reply_again_not_a_second_execution(svc):
    c = Client(svc)
    c.op(Op.OPEN_FILE_RO, session=3, data=b"big.bin")
    first = c.op(Op.TERMINATE_SESSION, session=3, seq=10)
    again = c.op(Op.TERMINATE_SESSION, session=3, seq=10)  # our ACK was lost: the client re-sends
    assert first == again and first[0].opcode == Op.ACK
    (r,) = c.op(Op.TERMINATE_SESSION, session=3, seq=11)  # a new request is executed
    assert nak(r, Err.INVALID_SESSION)


def test_sessions_are_bounded_per_server_and_idle_ones_expire(svc, monkeypatch):
    clients = [Client(svc, peer=("127.0.0.1", 20000 + i)) for i in range(SESSIONS_MAX + 1)]
    for c in clients[:-1]:
        assert clients and c.op(Op.OPEN_FILE_RO, data=b"big.bin")[0].opcode == Op.ACK
    assert nak(clients[-1].op(Op.OPEN_FILE_RO, data=b"big.bin")[0], Err.NO_SESSIONS_AVAILABLE)
    # idle sessions are closed when a new one is needed
    msg = mavlink.MAVLink_file_transfer_protocol_message(0, SYSID, 1, header(99, 0, Op.OPEN_FILE_RO, 7, 0,
                                                                                b"big.bin"))
    later_us = int((ftp_service.SESSION_IDLE_S + 1) * 1e6)
    assert svc.handle(wire(msg), ("127.0.0.1", 30000), later_us)
    (_, reply), = svc.outbox.drain()
    assert parse(reply.payload).opcode == Op.ACK and len(svc.sessions) == 1


def test_sessions_belong_to_their_client(svc):
    a, b = Client(svc, peer=("127.0.0.1", 1)), Client(svc, peer=("127.0.0.1", 2))
    a.op(Op.OPEN_FILE_RO, session=5, data=b"big.bin")
    assert nak(b.op(Op.READ_FILE, session=5)[0], Err.INVALID_SESSION)
    b.op(Op.RESET_SESSIONS)
    assert a.op(Op.READ_FILE, session=5)[0].opcode == Op.ACK


def test_requests_for_other_systems_or_components_are_not_ours(svc):
    c = Client(svc)
    assert c.raw(header(0, 0, Op.NONE), target=(SYSID + 1, 1)) == []
    msg = wire(mavlink.MAVLink_file_transfer_protocol_message(0, SYSID, 2, header(0, 0, Op.NONE)))
    assert not svc.handle(msg, ("127.0.0.1", 1), 0)


def test_hostile_sizes_and_offsets_are_answered_within_bounds(svc):
    c = Client(svc)
    c.op(Op.OPEN_FILE_RO, session=0, data=b"big.bin")
    for size in (0, 1, 238, 239, 240, 255):
        for offset in (0, len(BIG) - 1, len(BIG), 2**32 - 1):
            replies = c.raw(header(c.seq, 0, Op.BURST_READ_FILE, size, offset))
            c.seq += 1
            assert 1 <= len(replies) <= BURST_PACKETS
            assert all(len(r.data) <= MAX_DATA for r in replies)
            if offset >= len(BIG):
                assert nak(replies[0], Err.EOF)
    # a header whose size exceeds the data: the data is capped, the path still resolves
    (r,) = c.raw(header(50, 1, Op.OPEN_FILE_RO, 255, 0, b"big.bin"))
    assert r.opcode == Op.ACK


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 65535), st.integers(0, 3), st.integers(0, 255), st.integers(0, 255),
                          st.sampled_from([0, 1, 239, 5119, 5120, 2**32 - 1]) | st.integers(0, 2**32 - 1),
                          st.sampled_from([b"big.bin", b"dir/small.txt", b"dir", b"/", b"..", b""])
                          | st.binary(max_size=239), st.integers(0, 3)),
                min_size=1, max_size=12))
def test_any_request_sequence_gets_bounded_well_formed_replies(reqs):
    files = FileTree()
    files.add("big.bin", lambda q: BIG)
    files.add("dir/small.txt", lambda q: SMALL)
    svc = FtpService(files, Outbox(), SYSID, 1)
    for seq, session, opcode, size, offset, data, who in reqs:
        c = Client(svc, peer=("127.0.0.1", 1000 + who))
        replies = c.raw(header(seq, session, opcode, size, offset, data))
        assert 1 <= len(replies) <= BURST_PACKETS
        for r in replies:
            assert r.opcode in (Op.ACK, Op.NAK) and r.req_opcode == opcode and r.session == session
            assert len(r.data) <= MAX_DATA and (r.opcode == Op.ACK or len(r.data) == 1)
        assert len(svc.sessions) <= SESSIONS_MAX and len(svc._last) <= ftp_service.CLIENTS_MAX


def _open_at(svc, peer, session: int, now_us: int, seq: int = 0):
    payload = header(seq, session, Op.OPEN_FILE_RO, 7, 0, b"big.bin")
    msg = mavlink.MAVLink_file_transfer_protocol_message(0, SYSID, 1, payload)
    assert svc.handle(wire(msg), peer, now_us)
    (_, reply), = svc.outbox.drain()
    return parse(reply.payload)


def test_one_peer_cannot_hold_every_session_and_another_is_locked_out_seconds_at_most(svc):
    """design.md §6.3: at most SESSIONS_PER_PEER per peer address; when the server is full,
    another peer's session idle for CONTESTED_IDLE_S is closed for a newcomer."""
    hog1, hog2, qgc = ("127.0.0.1", 1), ("127.0.0.1", 2), ("127.0.0.1", 3)
    assert SESSIONS_PER_PEER < SESSIONS_MAX
    for s in range(SESSIONS_PER_PEER):
        assert _open_at(svc, hog1, s, 0).opcode == Op.ACK
    assert nak(_open_at(svc, hog1, 9, 0), Err.NO_SESSIONS_AVAILABLE)   # its own bound
    for s in range(SESSIONS_MAX - SESSIONS_PER_PEER):
        assert _open_at(svc, hog2, s, 0).opcode == Op.ACK
    assert nak(_open_at(svc, qgc, 0, 1_000_000), Err.NO_SESSIONS_AVAILABLE)  # all busy a moment ago
    later = int((CONTESTED_IDLE_S + 0.1) * 1e6)
    assert _open_at(svc, qgc, 0, later, seq=1).opcode == Op.ACK            # an idle one is reclaimed
    assert len(svc.sessions) == SESSIONS_MAX
