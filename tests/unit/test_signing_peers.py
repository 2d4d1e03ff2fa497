"""Signing and peers (design.md §6.3): while a link signs, an unsigned sender's HEARTBEAT is
accepted (the signing allow-list) but does not make it a telemetry peer; a signed sender does."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.gcs_link import GcsLink

KEY = bytes(range(32))


def _client(key: bytes | None):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    mav = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 2
        mav.signing.timestamp = int(time.time() * 1e5)
    return sock, mav


def _heartbeat(mav) -> bytes:
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                             0, 0, 0, 3).pack(mav)


def _receive(link: GcsLink, n: int) -> list:
    out: list = []
    deadline = time.monotonic() + 5.0
    while len(out) < n and time.monotonic() < deadline:
        out += link.receive()
        time.sleep(0.005)
    return out


def test_an_unsigned_heartbeat_is_accepted_but_makes_no_peer_while_signing():
    link = GcsLink("api", ("127.0.0.1", 0), None, 1, 1, signing_key=KEY)
    unsigned, u_mav = _client(None)
    signed, s_mav = _client(KEY)
    try:
        unsigned.sendto(_heartbeat(u_mav), ("127.0.0.1", link.port))
        got = _receive(link, 1)
        assert [(m.get_type(), a) for m, a in got] == [("HEARTBEAT", unsigned.getsockname())]
        assert unsigned.getsockname() not in link.peers and link.destinations() == []
        signed.sendto(_heartbeat(s_mav), ("127.0.0.1", link.port))
        got = _receive(link, 1)
        assert [a for _, a in got] == [signed.getsockname()]
        assert link.destinations() == [signed.getsockname()]
    finally:
        unsigned.close()
        signed.close()
        link.close()


def test_without_signing_any_valid_sender_is_a_peer():
    link = GcsLink("api", ("127.0.0.1", 0), None, 1, 1)
    client, mav = _client(None)
    try:
        client.sendto(_heartbeat(mav), ("127.0.0.1", link.port))
        assert len(_receive(link, 1)) == 1
        assert link.destinations() == [client.getsockname()]
    finally:
        client.close()
        link.close()
