"""Link sockets ask for a large receive buffer (autopilot.mavlink.sockets; docs/decisions.md)."""

from __future__ import annotations

import socket
from pathlib import Path

from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.sockets import RX_BUFFER_BYTES, enlarge_receive_buffer


def _expected_floor() -> int:
    """What any Linux kernel grants at least: the request capped at net.core.rmem_max (root
    may pass the cap with SO_RCVBUFFORCE)."""
    cap = Path("/proc/sys/net/core/rmem_max")
    return min(RX_BUFFER_BYTES, int(cap.read_text())) if cap.exists() else 0


def test_enlarge_receive_buffer_grants_at_least_the_capped_request_and_never_shrinks():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        before = s.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        granted = enlarge_receive_buffer(s)
        assert granted == s.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        assert granted >= max(before, _expected_floor())


def test_the_autopilot_links_are_opened_with_the_large_buffer():
    link = GcsLink("api", ("127.0.0.1", 0), None, 1, 1)
    try:
        assert link.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) >= _expected_floor()
    finally:
        link.close()
