"""The peer table of one ground-station link: bounded, expiring (design.md §6.2, §6.3).

Whoever sends a link a valid frame becomes its peer and gets what the link broadcasts. A
sender that never speaks again must not stay a destination for ever, nor may a crowd of
senders (one HEARTBEAT from each of thousands of ports) grow the table, and with it the cost
of every broadcast, without limit:

* a peer heard of for no packet for :data:`PEER_TIMEOUT_S` of wall time is forgotten (a
  ground station sends HEARTBEAT at 1 Hz: ten missed ones, as COM_DL_LOSS_T's default);
* at most :data:`MAX_PEERS` peers are kept; a new one beyond that evicts the least recently
  heard;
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
        self._entries: OrderedDict = OrderedDict()  # addr -> (value, last heard [s wall])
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

    def heard(self, addr, value, now_s: float) -> None:
        """``addr`` sent a valid packet at ``now_s``: keep (or refresh) it as the most recent peer,
        evicting the least recently heard one beyond the bound."""
        if addr == self.permanent:
            self._permanent_entry = (value, now_s)
            return
        entries = self._entries
        entries[addr] = (value, now_s)
        entries.move_to_end(addr)
        while len(entries) > self.max_peers:
            entries.popitem(last=False)
            self.evicted += 1

    def expire(self, now_s: float) -> None:
        """Forget the peers not heard of for ``timeout_s`` (the oldest first: stops at the first
        recent one)."""
        entries = self._entries
        limit = now_s - self.timeout_s
        while entries:
            addr, (_, last) = next(iter(entries.items()))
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
