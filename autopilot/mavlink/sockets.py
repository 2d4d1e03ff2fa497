"""Socket options shared by every MAVLink UDP endpoint (autopilot links, ground-station client).

At ``--speed max`` a vehicle's telemetry runs at many times its vehicle-time rate and a
ground station schedules setpoints in bursts; with the kernel's default receive buffer (about
200 small datagrams) a process descheduled for a fraction of a second loses datagrams on
loopback. Lost setpoints change the flight; lost ACKs fail commands. Every endpoint therefore
asks for :data:`RX_BUFFER_BYTES` (docs/decisions.md, "Lossless loopback links").

Secure by default (design.md §6.3): every socket of the autopilot and the plant binds
:data:`DEFAULT_BIND_HOST` unless a bind host is given; :func:`exposure_warning` is the one line
a process prints for a port it exposes beyond this machine, :func:`check_reachable` the refusal
of a destination that a loopback-bound socket cannot reach.
"""

from __future__ import annotations

import ipaddress
import socket
import sys

__all__ = ["RX_BUFFER_BYTES", "enlarge_receive_buffer", "DEFAULT_BIND_HOST", "is_loopback",
           "exposure_warning", "check_reachable"]

#: Where every socket binds unless told otherwise: this machine only (design.md §6.3).
DEFAULT_BIND_HOST = "127.0.0.1"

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


def is_loopback(host: str) -> bool:
    """True for an address (or a name resolving to one) on this machine's loopback only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def exposure_warning(prog: str, what: str, host: str, port: int) -> str | None:
    """The one-line stderr warning for a socket bound to ``host:port``, None on loopback."""
    if is_loopback(host):
        return None
    return (f"{prog}: warning: {what} port udp {host}:{port} is exposed to the network: any host "
            f"that reaches it can send to it (bound to {host} explicitly; default {DEFAULT_BIND_HOST})")


def check_reachable(what: str, bind_host: str, remote_host: str, option: str) -> None:
    """ValueError (one line) if a socket bound to loopback ``bind_host`` is to send to a
    non-loopback ``remote_host``: it cannot, and exposing the socket must be asked for."""
    if is_loopback(bind_host) and not is_loopback(remote_host):
        raise ValueError(f"{what}: {remote_host} is not on this machine and the socket binds {bind_host} "
                         f"(secure default): give {option} HOST or --bind HOST to expose it")
