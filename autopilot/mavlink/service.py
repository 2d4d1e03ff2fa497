"""The shape every ground-station microservice has (design.md §6.2).

A service is a small object with two methods, driven by the process shell
(``autopilot.__main__``), which owns the sockets and the vehicle clock:

* ``handle(msg, peer, now_us) -> bool``: a decoded pymavlink message from ``peer`` arrived;
  return True if the service consumed it.
* ``tick(now_us)``: called once per vehicle step (the HIL_SENSOR clock, µs) for timed output
  (streams, retransmissions, timeouts). Timeouts count in vehicle time.

Services never touch sockets: they build pymavlink message objects
(``pymavlink.dialects.v20.common.MAVLink_*_message``) and hand them to an :class:`Outbox`,
which the shell drains and packs with its own MAVLink 2 encoder (system id, component id,
sequence numbers, optional signing). Messages go either to every known ground-station peer
(``send``) or to one (``reply``).
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["mavlink", "Peer", "Outbox", "Service", "addressed_to_us"]

#: A peer is whatever the shell uses to address a sender (an (ip, port) tuple for UDP).
Peer = Hashable


@dataclass
class Outbox:
    """Messages produced by services in one step, drained by the shell."""

    items: list[tuple[Peer | None, mavlink.MAVLink_message]] = field(default_factory=list)

    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Send to every ground-station peer (broadcast to the configured GCS/API ports)."""
        self.items.append((None, msg))

    def reply(self, peer: Peer, msg: mavlink.MAVLink_message) -> None:
        """Send to one peer only."""
        self.items.append((peer, msg))

    def drain(self) -> list[tuple[Peer | None, mavlink.MAVLink_message]]:
        out, self.items = self.items, []
        return out


class Service(Protocol):
    def handle(self, msg: mavlink.MAVLink_message, peer: Peer, now_us: int) -> bool: ...

    def tick(self, now_us: int) -> None: ...


def addressed_to_us(target_system: int, target_component: int, sysid: int, compid: int) -> bool:
    """MAVLink routing rule: 0 is broadcast for both system and component."""
    return target_system in (0, sysid) and target_component in (0, compid)
