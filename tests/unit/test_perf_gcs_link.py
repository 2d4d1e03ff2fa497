"""The ground-station link's fast paths give what pymavlink gives:
batched datagrams, advancing sequence numbers, the fast decoder of the offboard setpoints."""

from __future__ import annotations

import math
import socket

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.gcs_link import MAX_BATCH_BYTES, GcsLink

SYSID, COMPID = 1, 1


def _setpoints(n: int) -> list:
    out = []
    for i in range(n):
        out.append(mavlink.MAVLink_set_position_target_local_ned_message(
            1000 + 10 * i, SYSID, COMPID, mavlink.MAV_FRAME_LOCAL_NED, 0b0000_1100_0000_0000 if i % 2 else 0,
            0.1 * i, -2.5, -5.0 + 1e-7 * i, 1.0, math.nan, -0.25, 0.0, 3.5e-3, -9.81, 1.5 - i, 0.0))
        out.append(mavlink.MAVLink_set_attitude_target_message(
            1000 + 10 * i, SYSID, COMPID, 0b0100_0011 if i % 3 else 0,
            [math.cos(0.01 * i), 0.0, math.sin(0.01 * i), 0.0], 0.0, 0.02 * i, 0.0, 0.5))
    return out


def _fields(m) -> dict:
    d = m.to_dict()
    return {k: (repr(v) if isinstance(v, float) else [repr(x) for x in v] if isinstance(v, list) else v)
            for k, v in d.items()}


@pytest.fixture
def link_and_sender():
    link = GcsLink("api", ("127.0.0.1", 0), None, SYSID, COMPID)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    yield link, tx
    link.close()
    tx.close()


def _collect(link: GcsLink, expect: int) -> list:
    got, tries = [], 0
    while len(got) < expect and tries < 2000:
        got += [m for m, _ in link.receive()]
        tries += 1
    return got


def test_fast_decoded_setpoints_equal_pymavlink_field_for_field(link_and_sender):
    link, tx = link_and_sender
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    msgs = _setpoints(6) + [mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)]
    frames = []
    for m in msgs:
        frames.append(m.pack(gcs))
        gcs.seq = (gcs.seq + 1) % 256
    tx.sendto(b"".join(frames[:5]), link.sock.getsockname())  # several frames in one datagram
    for f in frames[5:]:
        tx.sendto(f, link.sock.getsockname())
    got = _collect(link, len(frames))
    ref = mavlink.MAVLink(None)
    want = [ref.parse_char(f) for f in frames]
    assert [m.get_type() for m in got] == [m.get_type() for m in want]
    for a, b in zip(got, want):
        assert _fields(a) == _fields(b)
        assert (a.get_srcSystem(), a.get_srcComponent(), a.get_seq(), a.get_msgId()) == (
            b.get_srcSystem(), b.get_srcComponent(), b.get_seq(), b.get_msgId())
        assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
    assert link.bad_packets == 0


def test_fast_decoder_counts_a_corrupted_setpoint_and_keeps_the_rest(link_and_sender):
    link, tx = link_and_sender
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    good, bad = (m.pack(gcs) for m in _setpoints(1))
    bad = bytearray(bad)
    bad[12] ^= 0xFF  # payload byte: CRC mismatch
    tx.sendto(bytes(bad) + good, link.sock.getsockname())
    got = _collect(link, 1)
    assert [m.get_type() for m in got] == ["SET_POSITION_TARGET_LOCAL_NED"]
    assert link.bad_packets == 1


def test_signing_link_still_drops_unsigned_setpoints(link_and_sender):
    _, tx = link_and_sender
    link = GcsLink("api", ("127.0.0.1", 0), None, SYSID, COMPID, signing_key=bytes(range(32)))
    try:
        gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        for m in _setpoints(2) + [mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)]:
            tx.sendto(m.pack(gcs), link.sock.getsockname())
        got = _collect(link, 1)
        for _ in range(50):
            got += [m for m, _ in link.receive()]
        assert [m.get_type() for m in got] == ["HEARTBEAT"]
    finally:
        link.close()


def test_queued_frames_go_out_batched_in_order_with_advancing_sequence_numbers():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    link = GcsLink("gcs", ("127.0.0.1", 0), rx.getsockname(), SYSID, COMPID)
    try:
        msgs = [mavlink.MAVLink_named_value_float_message(i, f"v{i}".encode(), 0.5 * i) for i in range(300)]
        msgs.insert(7, mavlink.MAVLink_statustext_message(6, b"x" * 50))
        for m in msgs:
            link.queue(link.encode(m, {}))
        link.flush()
        link.flush()  # nothing left: sends nothing
        parser = mavlink.MAVLink(None)
        got, sizes = [], []
        while len(got) < len(msgs):
            data = rx.recv(65535)
            sizes.append(len(data))
            got += parser.parse_buffer(data) or []
        assert max(sizes) <= MAX_BATCH_BYTES
        assert len(sizes) < len(msgs) / 20  # batched: many frames per datagram
        assert [m.to_dict() for m in got] == [m.to_dict() for m in msgs]
        assert [m.get_seq() for m in got] == [i % 256 for i in range(len(msgs))]
        assert all(m.get_srcSystem() == SYSID and m.get_srcComponent() == COMPID for m in got)
        rx.settimeout(0.05)
        with pytest.raises(TimeoutError):
            rx.recv(65535)
    finally:
        link.close()
        rx.close()


def test_links_pack_a_shared_payload_with_their_own_sequence_numbers():
    a = GcsLink("gcs", ("127.0.0.1", 0), None, SYSID, COMPID)
    b = GcsLink("api", ("127.0.0.1", 0), None, SYSID, COMPID)
    try:
        m = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)
        shared: dict = {}
        fa, fb = a.encode(m, shared), b.encode(m, shared)
        assert fa == fb and a.encoder.seq == b.encoder.seq == 1
        a.encode(m)  # a reply on one link only
        shared = {}
        fa, fb = a.encode(m, shared), b.encode(m, shared)
        assert fa != fb
        p = mavlink.MAVLink(None)
        assert (p.parse_char(fa).get_seq(), p.parse_char(fb).get_seq()) == (2, 1)
        ref = mavlink.MAVLink(None, srcSystem=SYSID, srcComponent=COMPID)
        ref.seq = 1
        assert fb == m.pack(ref)
    finally:
        a.close()
        b.close()


def test_a_signing_link_signs_what_it_encodes():
    key = bytes(range(32))
    link = GcsLink("gcs", ("127.0.0.1", 0), None, SYSID, COMPID, signing_key=key)
    try:
        buf = link.encode(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3), {})
        rx = mavlink.MAVLink(None)
        rx.signing.secret_key = key
        msg = rx.parse_char(buf)
        assert msg.get_type() == "HEARTBEAT" and msg.get_signed() and link.encoder.seq == 1
    finally:
        link.close()
