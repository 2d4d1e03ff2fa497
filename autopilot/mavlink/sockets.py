"""Socket options shared by every MAVLink UDP endpoint (autopilot links, ground-station client).

At ``--speed max`` a vehicle's telemetry runs at many times its vehicle-time rate and a
ground station schedules setpoints in bursts; with the kernel's default receive buffer (about
200 small datagrams) a process descheduled for a fraction of a second loses datagrams on
loopback. Lost setpoints change the flight; lost ACKs fail commands. Every endpoint therefore
asks for :data:`RX_BUFFER_BYTES` (docs/decisions.md, "Lossless loopback links").
"""

from __future__ import annotations

import socket
import sys

__all__ = ["RX_BUFFER_BYTES", "enlarge_receive_buffer"]

#: Receive buffer asked for on each link socket [bytes].
RX_BUFFER_BYTES = 4 * 1024 * 1024
#: Linux SO_RCVBUFFORCE (not exported by the socket module): past net.core.rmem_max, with
#: CAP_NET_ADMIN.
_SO_RCVBUFFORCE = 33


def enlarge_receive_buffer(sock: socket.socket, size: int = RX_BUFFER_BYTES) -> int:
    """Ask for a ``size``-byte receive buffer; return what the kernel granted [bytes].

    Best effort, never fails: SO_RCVBUF is capped at net.core.rmem_max; when that cap bites
    on Linux, SO_RCVBUFFORCE is tried (it needs CAP_NET_ADMIN); otherwise the larger of the
    default and the cap stays.
    """
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)
    except OSError:
        pass
    granted = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    if granted < size and sys.platform.startswith("linux"):
        try:
            sock.setsockopt(socket.SOL_SOCKET, _SO_RCVBUFFORCE, size)
        except OSError:
            pass
        granted = sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    return granted
