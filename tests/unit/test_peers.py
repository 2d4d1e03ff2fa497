"""Peers and load (design.md §6.3): the peer table is bounded and expires, the configured
remote stays; a ground-station link reads at most its budget of datagrams per call."""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.gcs_link import RX_BUDGET, GcsLink
from autopilot.mavlink.peers import MAX_PEERS, PEER_TIMEOUT_S, PeerTable

REMOTE = ("127.0.0.1", 14550)


def _addr(i: int) -> tuple[str, int]:
    return ("127.0.0.1", 20000 + i)


def test_a_silent_peer_expires_after_the_timeout():
    t = PeerTable(REMOTE, max_peers=4, timeout_s=5.0)
    t.heard(_addr(1), "a", 100.0)
    t.heard(_addr(2), "b", 103.0)
    t.expire(104.9)
    assert list(t) == [_addr(1), _addr(2)]
    t.expire(105.0)                       # 5 s without a packet from 1
    assert list(t) == [_addr(2)] and t.expired == 1
    t.heard(_addr(2), "b", 107.0)         # heard again: its clock restarts
    t.expire(111.0)
    assert list(t) == [_addr(2)]
    t.expire(112.0)
    assert len(t) == 0


def test_the_table_is_bounded_and_evicts_the_least_recently_heard():
    t = PeerTable(REMOTE, max_peers=3, timeout_s=60.0)
    for i in range(3):
        t.heard(_addr(i), i, float(i))
    t.heard(_addr(0), 0, 3.0)             # 0 spoke again: 1 is now the least recently heard
    t.heard(_addr(9), 9, 4.0)
    assert list(t) == [_addr(2), _addr(0), _addr(9)]
    assert t.evicted == 1 and t.get(_addr(1)) is None
    for i in range(100, 400):
        t.heard(_addr(i), i, 5.0)
    assert len(t) == 3 and list(t) == [_addr(397), _addr(398), _addr(399)]


def test_the_configured_remote_is_never_expired_nor_evicted():
    t = PeerTable(REMOTE, max_peers=2, timeout_s=5.0)
    t.heard(REMOTE, "gcs", 0.0)
    for i in range(50):
        t.heard(_addr(i), i, 1.0 + i)
    t.expire(1e6)
    assert list(t) == [REMOTE] and t.get(REMOTE) == "gcs"


def test_defaults():
    assert 8 <= MAX_PEERS <= 64
    assert 3.0 <= PEER_TIMEOUT_S <= 30.0


def _heartbeat(src: int) -> bytes:
    enc = mavlink.MAVLink(None, srcSystem=src, srcComponent=190)
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                             0, 0, 0, 3).pack(enc)


@pytest.fixture
def link():
    lk = GcsLink("gcs", ("127.0.0.1", 0), REMOTE, 1, 1)
    yield lk
    lk.close()


def _wait_queued(lk: GcsLink, n_expected: int) -> list:
    """Receive until ``n_expected`` messages came (loopback delivery is not instantaneous)."""
    got: list = []
    deadline = time.monotonic() + 5.0
    while len(got) < n_expected and time.monotonic() < deadline:
        batch = lk.receive()
        assert len(batch) <= RX_BUDGET
        got += batch
        if not batch:
            time.sleep(0.005)
    return got


def test_a_link_reads_at_most_its_budget_per_call(link):
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        n = 3 * RX_BUDGET + 5
        for _ in range(n):
            tx.sendto(_heartbeat(255), ("127.0.0.1", link.port))
        time.sleep(0.05)
        first = link.receive()
        assert len(first) == RX_BUDGET            # the rest wait in the kernel's buffer
        rest = _wait_queued(link, n - RX_BUDGET)
        assert len(rest) == n - RX_BUDGET         # nothing lost, just later
    finally:
        tx.close()


def test_many_one_heartbeat_peers_leave_the_table_at_its_bound(link):
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(3 * MAX_PEERS)]
    try:
        for s in socks:
            s.sendto(_heartbeat(255), ("127.0.0.1", link.port))
        got = _wait_queued(link, len(socks))
        assert len(got) == len(socks)
        assert len(link.peers) == MAX_PEERS
        last = [("127.0.0.1", s.getsockname()[1]) for s in socks[-MAX_PEERS:]]
        assert sorted(link.peers) == sorted(last)   # the most recently heard
        assert REMOTE in link.destinations()        # the configured remote is always one
    finally:
        for s in socks:
            s.close()


def test_a_ground_station_is_not_evicted_by_heartbeat_only_peers():
    """A peer that sent ground-station traffic stays while heartbeat-only peers come and go
    (design.md §6.3); only another ground station may take its place."""
    t = PeerTable(REMOTE, max_peers=4, timeout_s=60.0)
    t.heard(_addr(1), "qgc", 0.0, ground_station=True)
    t.heard(_addr(1), "qgc", 0.5)                    # its heartbeats keep the flag
    for k in range(10):                              # 64 ports, again and again, all more recent
        for i in range(100, 164):
            t.heard(_addr(i), i, 1.0 + k + i * 1e-3)
    assert t.get(_addr(1)) == "qgc" and t.is_ground_station(_addr(1)) and len(t) == 4
    for i in range(2, 5):                            # a table of ground stations only
        t.heard(_addr(i), i, 20.0, ground_station=True)
    t.heard(_addr(200), 200, 21.0)                   # a heartbeat-only newcomer is not kept
    assert t.get(_addr(200)) is None and sorted(t) == [_addr(i) for i in range(1, 5)]
    t.heard(_addr(5), 5, 22.0, ground_station=True)  # another ground station evicts the oldest one
    assert t.get(_addr(1)) is None and t.get(_addr(5)) == 5
    t.expire(1e6)                                    # and a ground station still expires
    assert len(t) == 0


def test_a_link_keeps_a_ground_station_among_a_crowd_of_heartbeat_ports(link):
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    crowd = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(64)]
    enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    try:
        gcs.sendto(_heartbeat(255) + mavlink.MAVLink_param_request_read_message(
            1, 1, b"MPC_LAND_SPEED", -1).pack(enc), ("127.0.0.1", link.port))
        assert len(_wait_queued(link, 2)) == 2
        for _ in range(3):
            for s in crowd:
                s.sendto(_heartbeat(200), ("127.0.0.1", link.port))
            _wait_queued(link, len(crowd))
        me = ("127.0.0.1", gcs.getsockname()[1])
        assert me in link.peers and me in link.destinations() and len(link.peers) == MAX_PEERS
    finally:
        gcs.close()
        for s in crowd:
            s.close()
