"""The one wait loop every ground-station flight card uses (STYLE habit 8).

Modelled on ArduPilot autotest's ``wait_and_maintain``: a *getter* fetches the current value
(pumping the link as it does), a *validator* says whether the condition holds, the timeout
and the optional hold time count in **vehicle time** (the autopilot's ``time_boot_ms``, with
wall time as the fallback before any has arrived), one progress line is printed per vehicle
second, and a timeout raises :class:`WaitTimeout` carrying the last value seen.

Vehicle time can stop (the plant stopped stepping, the link dropped): a wall-clock watchdog
(``stall_timeout_s``) turns that into a :class:`WaitTimeout` too, so no wait ever hangs.

Pure of sockets: the clocks are injected, so the loop is unit-tested with fakes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

__all__ = ["WaitTimeout", "VehicleClock", "RetryTimer", "wait_and_maintain", "DEFAULT_STALL_TIMEOUT_S",
           "DEFAULT_BACKLOG_GRACE_S"]

#: Wall seconds without any vehicle-clock progress before a wait gives up.
DEFAULT_STALL_TIMEOUT_S = 5.0
#: Longest a spent wait budget is deferred while received messages are still unread [s, wall].
DEFAULT_BACKLOG_GRACE_S = 5.0


class WaitTimeout(TimeoutError):
    """A wait did not see its condition (held for its minimum duration) in time.

    Attributes
    ----------
    description : what was being waited for.
    timeout_s : the vehicle-time budget [s].
    last_value : the getter's last value (None if it never returned one).
    stalled : True when the vehicle clock stopped advancing (link or plant lost).
    """

    def __init__(self, description: str, timeout_s: float, last_value: Any, stalled: bool = False):
        self.description = description
        self.timeout_s = timeout_s
        self.last_value = last_value
        self.stalled = stalled
        why = "vehicle clock stalled" if stalled else f"not reached within {timeout_s:g} s vehicle time"
        super().__init__(f"timed out waiting for {description}: {why}; last value: {last_value!r}")


class VehicleClock:
    """A monotone seconds clock that follows the vehicle once it has been heard.

    Before the first :meth:`observe` it runs on the wall clock; from then on it is the
    vehicle's time plus a fixed offset chosen so the clock is continuous at the switch. A
    vehicle reboot (time going backwards) re-anchors the offset instead of jumping back.

    Parameters
    ----------
    wall : the wall clock [s] (``time.monotonic`` by default; injected in tests).
    """

    def __init__(self, wall: Callable[[], float] = time.monotonic):
        self._wall = wall
        self._wall0 = wall()
        self._offset: float | None = None
        self._vehicle_s: float | None = None

    @property
    def has_vehicle_time(self) -> bool:
        """True once a vehicle time stamp has been observed."""
        return self._vehicle_s is not None

    @property
    def vehicle_s(self) -> float | None:
        """The last observed vehicle time [s] (its own origin), or None."""
        return self._vehicle_s

    def observe(self, vehicle_s: float) -> None:
        """Feed a vehicle time stamp [s] (e.g. ``time_boot_ms / 1000``)."""
        if self._vehicle_s is not None and vehicle_s < self._vehicle_s:
            if self._vehicle_s - vehicle_s < 1.0:
                return  # reordered packet: keep the clock monotone
            self._offset = self.now() - vehicle_s  # reboot: re-anchor
        elif self._offset is None:
            self._offset = (self._wall() - self._wall0) - vehicle_s
        self._vehicle_s = vehicle_s

    def now(self) -> float:
        """Current time [s]: vehicle time (offset) if heard, else wall time since creation."""
        if self._vehicle_s is None or self._offset is None:
            return self._wall() - self._wall0
        return self._vehicle_s + self._offset


class RetryTimer:
    """When an unanswered request is sent again: ``interval_s`` after the last send, counted in
    wall time *or* in vehicle time, whichever passes first.

    The waits time out in vehicle time; an unpaced simulation (``--speed max``) can run that
    many times faster than the wall clock, and a request re-sent on the wall clock alone would
    be sent once per timeout, so one lost datagram would fail the exchange.

    Parameters
    ----------
    clock : the vehicle clock [s] (:meth:`VehicleClock.now`).
    interval_s : the retry interval [s].
    wall : the wall clock [s].
    """

    def __init__(self, clock: Callable[[], float], interval_s: float,
                 wall: Callable[[], float] = time.monotonic):
        self._clock, self._wall, self.interval_s = clock, wall, interval_s
        self._sent: tuple[float, float] | None = None

    def due(self) -> bool:
        """True if nothing was sent yet or ``interval_s`` has passed on either clock."""
        if self._sent is None:
            return True
        wall0, clock0 = self._sent
        return (self._wall() - wall0 > self.interval_s
                or abs(self._clock() - clock0) > self.interval_s)

    def sent(self) -> None:
        """Record a send now."""
        self._sent = (self._wall(), self._clock())


def wait_and_maintain(
    getter: Callable[[], Any],
    validator: Callable[[Any], bool],
    *,
    timeout_s: float,
    description: str,
    clock: Callable[[], float],
    minimum_duration_s: float = 0.0,
    progress: Callable[[str], None] | None = print,
    stall_timeout_s: float = DEFAULT_STALL_TIMEOUT_S,
    wall: Callable[[], float] = time.monotonic,
    backlog: Callable[[], bool] | None = None,
    backlog_grace_s: float = DEFAULT_BACKLOG_GRACE_S,
) -> Any:
    """Wait until ``validator(getter())`` holds for ``minimum_duration_s``; return that value.

    Parameters
    ----------
    getter : returns the current value; it should block briefly (pump the link) so the loop
        does not spin. Returning None means "no new value yet": the validator is not called.
    validator : True when the condition holds for a value.
    timeout_s : budget in ``clock`` seconds (vehicle time) [s].
    description : what is awaited, for progress lines and the error.
    clock : the time base [s], normally :meth:`VehicleClock.now`.
    minimum_duration_s : how long the condition must hold without a break [s].
    progress : called with one line per clock second (None: silent).
    stall_timeout_s : wall seconds without ``clock`` advancing before giving up.
    wall : the wall clock for the stall watchdog.
    backlog : True while received messages are still waiting to be read. The budget is then
        not declared spent until they are read (for at most ``backlog_grace_s`` wall seconds
        past it): a ground station that was descheduled for a while reads, first, what the
        vehicle sent in that while, and a vehicle time stamp newer than the deadline must not
        end the wait before the answer sent just before it has been seen.
    backlog_grace_s : the most wall time the backlog may defer a spent budget [s].

    Raises
    ------
    WaitTimeout
        With the last value, on timeout or on a stalled clock.
    """
    if timeout_s <= 0:
        raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
    if minimum_duration_s < 0:
        raise ValueError(f"minimum_duration_s must be >= 0, got {minimum_duration_s}")
    t_start = clock()
    last_tick = t_start
    last_clock, last_clock_wall = t_start, wall()
    held_since: float | None = None
    last_value: Any = None
    spent_wall: float | None = None  # wall time the budget was first found spent, with a backlog
    while True:
        value = getter()
        now = clock()
        if now != last_clock:
            last_clock, last_clock_wall = now, wall()
        elif wall() - last_clock_wall > stall_timeout_s:
            raise WaitTimeout(description, timeout_s, last_value, stalled=True)
        if value is not None:
            last_value = value
            if validator(value):
                if held_since is None:
                    held_since = now
                if now - held_since >= minimum_duration_s:
                    return value
            else:
                held_since = None
        if now - t_start >= timeout_s:
            if backlog is None or not backlog():
                raise WaitTimeout(description, timeout_s, last_value)
            if spent_wall is None:
                spent_wall = wall()
            elif wall() - spent_wall > backlog_grace_s:
                raise WaitTimeout(description, timeout_s, last_value)
        if progress is not None and now - last_tick >= 1.0:
            last_tick = now
            held = f", held {now - held_since:.1f}/{minimum_duration_s:g} s" if held_since is not None else ""
            progress(f"waiting for {description}: {last_value!r} ({now - t_start:.0f}/{timeout_s:g} s{held})")
