"""Message streams and one-shot message requests (MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE).

mavlink.io, "Message Interval" and "Request Message" (command protocol): a ground station sets
a stream's interval in µs (``-1`` disables it, ``0`` restores the default rate) or asks for one
instance of a message; the vehicle ACKs the command, then emits the message. Services register
what they can produce here:

* :meth:`MessageRegistry.register_stream` — a periodic message with a default rate (a callable,
  so a rate parameter takes effect live), emitted by :meth:`MessageRegistry.tick` in vehicle
  time to every ground-station peer. A stream is also requestable.
* :meth:`MessageRegistry.register_message_provider` — a message that can be requested (e.g.
  AUTOPILOT_VERSION, AVAILABLE_MODES with its index in param2).

The registry is itself a :class:`~autopilot.mavlink.service.Service` (``handle`` consumes
nothing; ``tick`` emits the due streams): the shell ticks it once per vehicle step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from autopilot.mavlink.service import Outbox, Peer, mavlink
from autopilot.mavlink.validate import INT32_MAX, MSG_ID_MAX, finite, integral

__all__ = ["MessageRequest", "MessageRegistry", "StreamFn", "ProviderFn"]

US_PER_S = 1_000_000
_NEVER = float("inf")  # no stream running: nothing is due until an interval changes


@dataclass(frozen=True)
class MessageRequest:
    """A MAV_CMD_REQUEST_MESSAGE: ``params`` are param2..param6 (message-specific)."""

    msg_id: int
    params: tuple[float, ...]
    now_us: int
    peer: Peer | None = None


#: A stream produces the messages to send now (possibly none, e.g. no data yet).
StreamFn = Callable[[int], list]
#: A provider answers a request; raise ValueError for invalid request parameters.
ProviderFn = Callable[[MessageRequest], list]


@dataclass
class _Stream:
    fn: StreamFn
    default_hz: Callable[[], float]
    fixed: bool
    interval_us: int | None = None  # None: default rate; -1: off
    next_us: int | None = None


class MessageRegistry:
    """Streams and providers by MAVLink message id (module doc)."""

    def __init__(self, outbox: Outbox):
        self.outbox = outbox
        self._streams: dict[int, _Stream] = {}
        self._providers: dict[int, ProviderFn] = {}
        self._rate_cache: dict[int, int] | None = None  # default intervals [µs], when caching is on
        # with the rate cache on, the earliest next_us of the running streams: a tick before it
        # has nothing to do (None: unknown, run the full tick; intervals changed or no cache)
        self._wake_us: int | None = None

    # --- registration ------------------------------------------------------------------------
    def register_message_provider(self, msg_id: int, fn: ProviderFn) -> None:
        self._providers[int(msg_id)] = fn

    def register_stream(self, msg_id: int, fn: StreamFn, default_hz: float | Callable[[], float],
                        fixed: bool = False) -> None:
        """``fixed`` streams (HEARTBEAT) refuse interval changes."""
        rate = default_hz if callable(default_hz) else (lambda hz=float(default_hz): hz)
        self._streams[int(msg_id)] = _Stream(fn, rate, fixed)
        self._wake_us = None
        self._providers.setdefault(int(msg_id), lambda req, f=fn: f(req.now_us))

    # --- commands ----------------------------------------------------------------------------
    def use_rate_cache(self, on: bool) -> None:
        """Cache each stream's default interval (read once, until :meth:`invalidate_rates`). Only for
        default rates that change through something that calls :meth:`invalidate_rates` (the shell
        wires it to the parameter store's change listener); off by default."""
        self._rate_cache = {} if on else None
        self._unpark()

    def invalidate_rates(self) -> None:
        """Forget the cached default intervals (a rate parameter may have changed)."""
        if self._rate_cache is not None:
            self._rate_cache.clear()
        self._unpark()

    def _unpark(self) -> None:
        """Streams parked as off are looked at again on the next tick."""
        for s in self._streams.values():
            if s.next_us == _NEVER:
                s.next_us = None
        self._wake_us = None

    def interval_us(self, msg_id: int) -> int:
        """Current interval [µs] of a stream (-1 off), as MESSAGE_INTERVAL reports it."""
        key = int(msg_id)
        s = self._streams[key]
        if s.interval_us is not None:
            return s.interval_us
        cache = self._rate_cache
        if cache is not None:
            v = cache.get(key)
            if v is None:
                v = cache[key] = self._default_interval_us(s)
            return v
        return self._default_interval_us(s)

    @staticmethod
    def _default_interval_us(s: _Stream) -> int:
        hz = s.default_hz()
        return -1 if hz <= 0 else int(round(US_PER_S / hz))

    def set_interval(self, msg_id: int, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL; returns the MAV_RESULT."""
        key = integral(msg_id, 0, MSG_ID_MAX)
        interval = finite(interval_us)
        s = None if key is None else self._streams.get(key)
        # MESSAGE_INTERVAL reports the interval as an int32 [µs]: nothing longer is representable
        if s is None or interval is None or not -1 <= interval <= INT32_MAX:
            return mavlink.MAV_RESULT_DENIED
        if s.fixed:
            return mavlink.MAV_RESULT_DENIED
        if interval_us == 0:
            s.interval_us = None
        elif interval_us == -1:
            s.interval_us = -1
        else:
            s.interval_us = max(1, int(round(interval)))
        s.next_us = None
        self._wake_us = None
        return mavlink.MAV_RESULT_ACCEPTED

    def request(self, req: MessageRequest) -> tuple[int, list]:
        """MAV_CMD_REQUEST_MESSAGE: (MAV_RESULT, messages to send after the ACK)."""
        key = integral(req.msg_id, 0, MSG_ID_MAX)
        fn = None if key is None else self._providers.get(key)
        if fn is None:
            return mavlink.MAV_RESULT_DENIED, []
        try:
            msgs = fn(req)
        except ValueError:  # a provider's refusal of its request parameters
            return mavlink.MAV_RESULT_DENIED, []
        if not msgs:
            return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, []
        return mavlink.MAV_RESULT_ACCEPTED, list(msgs)

    def has(self, msg_id: int) -> bool:
        return int(msg_id) in self._providers

    # --- Service -----------------------------------------------------------------------------
    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        return False

    def tick(self, now_us: int) -> None:
        """Emit every stream that is due (vehicle time). With the rate cache on, a tick before the
        earliest due time returns at once (every stream would skip it), and a stream found off is
        parked (next time _NEVER) until an interval or a rate changes; a stream not due is skipped
        before its interval is looked up."""
        wake = self._wake_us
        if wake is not None and now_us < wake:
            return
        cached = self._rate_cache is not None
        interval_us = self.interval_us
        send = self.outbox.send
        wake = _NEVER
        for sid, s in self._streams.items():
            nxt = s.next_us
            if nxt is not None and now_us < nxt:
                if nxt < wake:
                    wake = nxt
                continue
            interval = interval_us(sid)
            if interval <= 0:
                s.next_us = _NEVER if cached else None
                continue
            if nxt is None:
                nxt = now_us
            for m in s.fn(now_us):
                send(m)
            nxt += interval
            if nxt <= now_us:  # fell behind (coarse ticks): do not burst
                nxt = now_us + interval
            s.next_us = nxt
            if nxt < wake:
                wake = nxt
        if cached:
            self._wake_us = wake
