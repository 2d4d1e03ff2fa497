"""The plant answers only its configured autopilot (design.md §6.3): sitl.link.HilServer's receive
path against the configured autopilot's socket and a second one on loopback (no processes)."""

from __future__ import annotations

import socket
from contextlib import contextmanager
from types import SimpleNamespace

from autopilot.mavlink.framing import new_parser, pack
from autopilot.mavlink.hil_codec import HilCodec, encode_actuators, mavlink
from autopilot.model.datatypes import ActuatorCommand
from autopilot.model.geo import Home
from sitl.link import HilServer, LinkConfig

HOME = Home(51.0784, -114.1340, 1111.0)
CFG = LinkConfig(imu_rate_hz=100.0, heartbeat_hz=1.0, truth_rate_hz=100.0, resend_timeout_s=0.2,
                 autopilot_timeout_s=1.0)


class Sock:
    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.mav = new_parser(1, 1)
        self.addr = self.sock.getsockname()

    def heartbeat(self, to) -> None:
        hb = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_TRICOPTER, mavlink.MAV_AUTOPILOT_GENERIC, 0,
                                               0,
                                               mavlink.MAV_STATE_ACTIVE, 3)
        self.sock.sendto(pack(self.mav, hb), to)

    def actuators(self, to, t_us: int, w: float = 0.5) -> None:
        cmd = ActuatorCommand(t_us, w, 0.0, w, 0.0, 0.0, True)
        self.sock.sendto(pack(self.mav, encode_actuators(cmd)), to)


@contextmanager
def server(autopilot=None, clock=None):
    a, b = Sock(), Sock()
    kw = {} if clock is None else {"clock": clock}
    srv = HilServer(SimpleNamespace(), CFG, HilCodec(HOME), autopilot or a.addr, bind=("127.0.0.1", 0),
                    out=lambda line: None, **kw)
    try:
        yield srv, a, b
    finally:
        srv.close()
        a.sock.close()
        b.sock.close()


def receive(srv: HilServer, n: int, want_time_us=None) -> None:
    for _ in range(n):
        srv._receive(0.5, want_time_us)


def test_heartbeat_and_actuators_from_another_address_are_dropped_and_counted():
    with server() as (srv, autopilot, attacker):
        attacker.heartbeat(srv.address)
        attacker.actuators(srv.address, 0, w=1.0)
        receive(srv, 2, want_time_us=0)
        assert srv.stats.foreign_packets == 2 and srv._reply is None and not srv._heard
        assert srv.autopilot == autopilot.addr            # never re-targeted
        autopilot.heartbeat(srv.address)
        autopilot.actuators(srv.address, 0, w=0.25)
        receive(srv, 2, want_time_us=0)
        assert srv._heard and srv._reply is not None and srv._reply.w1 == 0.25
        assert srv.stats.foreign_packets == 2


def test_a_wildcard_autopilot_is_the_first_heartbeat_then_pinned():
    with server(autopilot=("0.0.0.0", 9)) as (srv, first, other):
        other.actuators(srv.address, 0)                   # actuators do not pin
        receive(srv, 1, want_time_us=0)
        assert srv._reply is None and srv.stats.foreign_packets == 1
        first.heartbeat(srv.address)
        receive(srv, 1)
        assert srv.autopilot == first.addr and srv._heard
        other.heartbeat(srv.address)
        receive(srv, 1)
        assert srv.autopilot == first.addr and srv.stats.foreign_packets == 2


def test_another_address_is_accepted_only_after_the_autopilot_fell_silent():
    now = [0.0]

    def clock():
        now[0] += 0.05
        return now[0]

    with server(clock=clock) as (srv, autopilot, successor):
        autopilot.heartbeat(srv.address)
        receive(srv, 1)
        successor.heartbeat(srv.address)                  # while the autopilot is alive: dropped
        receive(srv, 1)
        assert srv.autopilot == autopilot.addr and srv.stats.foreign_packets == 1
        frame = SimpleNamespace(time_us=0)
        assert srv._exchange(frame, [b""]) is None        # no answer for autopilot_timeout_s: silent
        assert srv.stats.reconnects == 1
        successor.heartbeat(srv.address)                  # a restarted autopilot, elsewhere
        receive(srv, 1)
        assert srv.autopilot == successor.addr and srv._heard
        autopilot.actuators(srv.address, 0)               # the old address is foreign now
        receive(srv, 1, want_time_us=0)
        assert srv._reply is None and srv.stats.foreign_packets == 2
