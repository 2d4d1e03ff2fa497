"""Ground-station UDP links, PX4-SITL style (design.md §6.2).

PX4 SITL binds one UDP port per link and sends to a well-known remote port: the ground
station link sends to 14550 (QGroundControl, MAVProxy listen there), the API link to 14540
(MAVSDK, pymavlink scripts). Whoever sends us a packet becomes a peer of that link and gets
everything the link broadcasts, so a client on any port works once it has spoken. The peer
table is bounded and peers expire (:mod:`autopilot.mavlink.peers`; the configured remote stays).

Per call, :meth:`GcsLink.receive` reads at most :data:`RX_BUDGET` datagrams; the rest wait in
the kernel's buffer for the next loop iteration, so a flood on a ground-station port slows that
port's traffic, never the simulator link, which the loop serves every iteration (design.md §6.3).

Each link has its own MAVLink 2 encoder (own sequence numbers, advancing with every frame
the link packs) and one parser per peer. Optional MAVLink 2 signing: with a secret key,
outgoing packets are signed and unsigned incoming packets are dropped (except HEARTBEAT and
RADIO_STATUS, as the signing specification allows), keeping unauthorised senders out; such an
allowed unsigned frame does not make its sender a peer, so it gets no broadcasts (design.md §6.3).

Outgoing frames are queued per destination (:meth:`GcsLink.queue`) and go out at
:meth:`GcsLink.flush` packed back to back into as few datagrams as fit in
:data:`MAX_BATCH_BYTES` each, as PX4's UDP links do (one send per loop iteration instead of
one per message; MAVLink allows several frames per datagram and every parser reads them in
order). Incoming unsigned offboard setpoints, the bulk of a script's traffic, are decoded by
:class:`autopilot.mavlink.framing.WireParser`'s fast path into the same pymavlink message
objects pymavlink builds; everything else, and every frame of a signing link, goes through
pymavlink.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.fastpack import PACK_ERRORS, packable, trimmed_payload
from autopilot.mavlink.framing import WireParser, fast_specs, frame
from autopilot.mavlink.peers import PeerTable
from autopilot.mavlink.sockets import enlarge_receive_buffer

__all__ = ["GcsLink", "MAX_BATCH_BYTES", "FAST_RX_MESSAGES", "RX_BUDGET"]

_MAX_DATAGRAM = 65535
_UNSIGNED_OK = {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS}
#: Largest batched datagram [bytes]: an Ethernet MTU (1500) less the IP and UDP headers, so a
#: batch never fragments on a real network. A MAVLink 2 frame is at most 280 bytes.
MAX_BATCH_BYTES = 1472
#: Incoming messages decoded by the fast path (numeric fields only): the offboard setpoint stream.
FAST_RX_MESSAGES = (mavlink.MAVLink_set_position_target_local_ned_message,
                    mavlink.MAVLink_set_attitude_target_message)
_FAST_RX = fast_specs(FAST_RX_MESSAGES)
#: Datagrams read per :meth:`GcsLink.receive` call, i.e. per link per loop iteration: about
#: 1,400 offboard setpoints, 7 s of a script's 100 Hz stream, in full datagrams.
RX_BUDGET = 64


@dataclass
class _Peer:
    parser: mavlink.MAVLink
    wire: WireParser | None = None  # the fast path (unsigned links only)


class GcsLink:
    """One UDP ground-station link.

    Parameters
    ----------
    name : "gcs" or "api" (for messages).
    bind : (host, port) to bind; port 0 picks a free port.
    remote : (host, port) to send to before any peer has spoken (14550 / 14540), or None.
    sysid, compid : our identity.
    signing_key : 32-byte secret for MAVLink 2 signing, or None.
    """

    def __init__(self, name: str, bind: tuple[str, int], remote: tuple[str, int] | None, sysid: int,
                 compid: int, signing_key: bytes | None = None):
        self.name = name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        enlarge_receive_buffer(self.sock)  # a script schedules setpoints in bursts (sockets.py)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.remote = remote
        self.sysid, self.compid = sysid, compid
        self._signing_key = None
        self.encoder = self._new_mav(sysid, compid)
        self.peers = PeerTable(permanent=remote)  # address -> _Peer
        if signing_key is not None:
            self.set_signing_key(signing_key, int(time.time() * 1e5))
        self._pending: dict[tuple[str, int], list[bytes]] = {}  # frames queued per destination
        self.bad_packets = 0
        self.unsigned_dropped = 0

    def set_signing_key(self, key: bytes, timestamp: int) -> None:
        """Sign with ``key`` from now on, starting at ``timestamp`` [10 µs]; the peers are forgotten
        (their parsers knew the old key, or none): each must speak again, signed."""
        self._signing_key = key
        sig = self.encoder.signing
        sig.secret_key, sig.sign_outgoing, sig.link_id, sig.timestamp = key, True, 1, timestamp
        self.peers = PeerTable(permanent=self.remote)

    @staticmethod
    def _new_mav(sysid: int, compid: int) -> mavlink.MAVLink:
        m = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        m.robust_parsing = True
        return m

    def fileno(self) -> int:
        return self.sock.fileno()

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def destinations(self) -> list[tuple[str, int]]:
        dests = list(self.peers)
        if self.remote is not None and self.remote not in self.peers:
            dests.append(self.remote)
        return dests

    def receive(self, budget: int = RX_BUDGET) -> list[tuple[mavlink.MAVLink_message, tuple[str, int]]]:
        """Read up to ``budget`` datagrams (the rest stay queued for the next call); decoded
        messages with their sender. Bad packets are counted; silent peers are forgotten."""
        out: list = []
        now = time.monotonic()
        self.peers.expire(now)
        for _ in range(budget):
            try:
                data, addr = self.sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:
                return out
            peer = self.peers.get(addr)
            if peer is None:
                parser = self._new_mav(self.sysid, self.compid)
                if self._signing_key is not None:
                    parser.signing.secret_key = self._signing_key
                    parser.signing.allow_unsigned_callback = lambda _m, msgid: msgid in _UNSIGNED_OK
                    wire = None
                else:
                    wire = WireParser(parser, specs=_FAST_RX)
                peer = _Peer(parser, wire)
            if peer.wire is not None:
                good, bad = peer.wire.parse(data)
                self.bad_packets += bad
            else:
                try:
                    msgs = peer.parser.parse_buffer(data) or []
                except Exception:  # pymavlink raises assorted errors on garbage
                    self.bad_packets += 1
                    continue
                good = [m for m in msgs if m.get_type() != "BAD_DATA"]
                self.bad_packets += len(msgs) - len(good)
            if good and (peer.wire is not None or any(m._signed for m in good)):
                # while signing, only a signed frame makes its sender a peer (design.md §6.3)
                # anything but HEARTBEAT / RADIO_STATUS shows a ground station (peers.py)
                gs = any(m.get_msgId() not in _UNSIGNED_OK for m in good)
                self.peers.heard(addr, peer, now, gs)
            for m in good:
                out.append((m, addr))
        return out

    def send(self, msg: mavlink.MAVLink_message, dest: tuple[str, int] | None = None) -> None:
        """Pack once (the link's next sequence number) and send at once to ``dest`` or to every
        destination of the link."""
        self.send_bytes(self.encode(msg), dest)

    def pack_key(self) -> tuple[int, int, int] | None:
        """What this link's packing of a message depends on, (sysid, compid, seq), when it is unsigned
        (links with equal keys pack a message into identical bytes); None when it signs."""
        e = self.encoder
        if e.signing.sign_outgoing:
            return None
        return e.srcSystem, e.srcComponent, e.seq

    def encode(self, msg: mavlink.MAVLink_message, shared: dict | None = None) -> bytes:
        """``msg`` as this link's next frame, advancing its sequence number. ``shared`` (a dict the
        caller keeps for one message across its links) holds the payload packed once for all of them.
        Unsigned frames are framed by :mod:`autopilot.mavlink.fastpack` (byte for byte pymavlink's)."""
        e = self.encoder
        if e.signing.sign_outgoing:
            try:
                buf = msg.pack(e)
            except PACK_ERRORS:  # a field that does not fit its type (design.md §6.3)
                buf = packable(msg).pack(e)
        else:
            body = None if shared is None else shared.get("body")
            if body is None:
                body = trimmed_payload(msg)
                if shared is not None:
                    shared["body"] = body
            buf = frame(body, msg.get_msgId(), type(msg).crc_extra, e.seq, e.srcSystem, e.srcComponent)
        e.seq = (e.seq + 1) % 256
        return buf

    def queue(self, buf: bytes, dest: tuple[str, int] | None = None) -> None:
        """Queue a packed frame for ``dest`` or every destination of the link, until :meth:`flush`."""
        pending = self._pending
        for d in ([dest] if dest is not None else self.destinations()):
            frames = pending.get(d)
            if frames is None:
                pending[d] = [buf]
            else:
                frames.append(buf)

    def flush(self) -> None:
        """Send the queued frames, in order, as few datagrams of at most MAX_BATCH_BYTES as hold them.
        Peers silent for PEER_TIMEOUT_S are forgotten here too (a link nobody writes to)."""
        self.peers.expire(time.monotonic())
        if not self._pending:
            return
        pending, self._pending = self._pending, {}
        for d, frames in pending.items():
            batch: list[bytes] = []
            size = 0
            for f in frames:
                if size + len(f) > MAX_BATCH_BYTES and batch:
                    self._sendto(b"".join(batch), d)
                    batch, size = [], 0
                batch.append(f)
                size += len(f)
            self._sendto(batch[0] if len(batch) == 1 else b"".join(batch), d)

    def send_bytes(self, buf: bytes, dest: tuple[str, int] | None = None) -> None:
        """Send an already packed frame to ``dest`` or to every destination of the link."""
        for d in ([dest] if dest is not None else self.destinations()):
            self._sendto(buf, d)

    def _sendto(self, buf: bytes, d: tuple[str, int]) -> None:
        try:
            self.sock.sendto(buf, d)
        except OSError:
            pass  # nobody listening (ICMP port unreachable): UDP is fire-and-forget

    def close(self) -> None:
        self.sock.close()
