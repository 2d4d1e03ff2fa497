"""The peer table of one ground-station link: bounded, expiring (design.md §6.2, §6.3).

Whoever sends a link a valid frame becomes its peer and gets what the link broadcasts. A
sender that never speaks again must not stay a destination for ever, nor may a crowd of
senders (one HEARTBEAT from each of thousands of ports) grow the table, and with it the cost
of every broadcast, without limit:

* a peer heard of for no packet for :data:`PEER_TIMEOUT_S` of wall time is forgotten (a
  ground station sends HEARTBEAT at 1 Hz: ten missed ones, as COM_DL_LOSS_T's default);
* at most :data:`MAX_PEERS` peers are kept; a new one beyond that evicts the least recently
  heard *heartbeat-only* peer: a peer that has shown it is a ground station (it sent anything
  but HEARTBEAT / RADIO_STATUS: commands, parameter or mission traffic, setpoints) is evicted
  only to make room for another such peer, so a crowd of heartbeat-only senders never pushes a
  ground station out (a heartbeat-only newcomer to a table full of ground stations is not kept);
* the link's configured remote (``--gcs`` / ``--api``, 14550 / 14540 by default) is a
  permanent destination, as in PX4: never expired, never evicted (nor counted in the bound).

A forgotten peer that speaks again is simply a new peer. Replies to a request go to its
sender whatever the table holds. Pure bookkeeping over any value per peer; the caller passes
the wall clock.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Iterator

__all__ = ["PeerTable", "MAX_PEERS", "PEER_TIMEOUT_S"]

#: Peers kept per link besides the configured remote.
MAX_PEERS = 16
#: Wall time without any packet after which a peer is forgotten [s].
PEER_TIMEOUT_S = 10.0


class PeerTable:
    """Peers of one link by address, least recently heard first.

    Parameters
    ----------
    permanent : the configured remote's address (never expired or evicted), or None.
    max_peers, timeout_s : the bound and the expiry (module doc).
    """

    def __init__(self, permanent: Hashable | None = None, max_peers: int = MAX_PEERS,
                 timeout_s: float = PEER_TIMEOUT_S):
        self.permanent = permanent
        self.max_peers = max_peers
        self.timeout_s = timeout_s
        self._entries: OrderedDict = OrderedDict()  # addr -> (value, last heard [s wall], ground station)
        self._permanent_entry: tuple | None = None
        self.evicted = 0
        self.expired = 0

    def get(self, addr):
        """The value kept for ``addr``, or None."""
        if addr == self.permanent:
            e = self._permanent_entry
        else:
            e = self._entries.get(addr)
        return None if e is None else e[0]

    def heard(self, addr, value, now_s: float, ground_station: bool = False) -> None:
        """``addr`` sent a valid packet at ``now_s``: keep (or refresh) it as the most recent peer,
        evicting beyond the bound (module doc). ``ground_station``: the packet showed it is one
        (remembered until the peer expires)."""
        if addr == self.permanent:
            self._permanent_entry = (value, now_s, True)
            return
        entries = self._entries
        old = entries.get(addr)
        gs = ground_station or (old is not None and old[2])
        entries[addr] = (value, now_s, gs)
        entries.move_to_end(addr)
        if len(entries) > self.max_peers:
            self._evict(addr, gs)

    def _evict(self, newcomer, newcomer_gs: bool) -> None:
        """Drop one peer: the least recently heard heartbeat-only one; else (all ground stations)
        the newcomer if it is heartbeat-only, or the least recently heard ground station."""
        entries = self._entries
        victim = next((addr for addr, e in entries.items() if not e[2]), None)
        if victim is None:
            victim = next(iter(entries)) if newcomer_gs else newcomer
        del entries[victim]
        self.evicted += 1

    def is_ground_station(self, addr) -> bool:
        """Has ``addr`` shown it is a ground station (module doc)?"""
        e = self._permanent_entry if addr == self.permanent else self._entries.get(addr)
        return e is not None and e[2]

    def expire(self, now_s: float) -> None:
        """Forget the peers not heard of for ``timeout_s`` (the oldest first: stops at the first
        recent one)."""
        entries = self._entries
        limit = now_s - self.timeout_s
        while entries:
            addr, (_, last, _) = next(iter(entries.items()))
            if last > limit:
                return
            del entries[addr]
            self.expired += 1

    def __iter__(self) -> Iterator:
        """The peers' addresses: the configured remote's first once it has spoken, then by recency."""
        if self._permanent_entry is not None:
            yield self.permanent
        yield from self._entries

    def __len__(self) -> int:
        return len(self._entries) + (self._permanent_entry is not None)

    def __contains__(self, addr) -> bool:
        return self.get(addr) is not None
