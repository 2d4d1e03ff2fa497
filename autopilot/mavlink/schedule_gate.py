"""Setpoint-gated lockstep: scheduled offboard streams and deferred commands (design.md §6.2).

A ground station that schedules offboard setpoints ahead of the vehicle clock
(``time_boot_ms`` in the future) gets two guarantees, which together make a script's flight
the same, bit for bit, at any simulation speed and machine load:

* **the clock waits for the schedule**: a step the schedule does not cover yet is held
  (bounded in wall time by the shell) until the ground station catches up
  (:meth:`autopilot.commander.vehicle.Vehicle.awaiting_setpoints`);
* **commands take effect where the schedule ends**: a COMMAND_LONG/INT or SET_MODE that
  arrives while the schedule runs ahead of the clock is deferred and executed just before
  the first step past the schedule, i.e. where the clock is held. A script that pauses its
  stream at a planned vehicle time and sends a command gets it executed on that step
  (``gcs_scripts.flight.plan.command_at``).

Both are the scheduling sender's own business (design.md §6.3): only commands from the
*source* that owns the scheduled stream (its peer address, sysid and compid:
:attr:`autopilot.mavlink.offboard.OffboardService.owner`) are deferred, never another ground
station's; and the commands that bring the vehicle down or home -- NAV_LAND,
NAV_RETURN_TO_LAUNCH, COMPONENT_ARM_DISARM with param1 0 (disarm), DO_FLIGHTTERMINATION, and
DO_SET_MODE / SET_MODE / DO_SET_STANDARD_MODE to a land or return mode -- are never deferred
(:func:`urgent`). The schedule itself is bounded (COM_OF_AHEAD_MAX, the offboard service).

Pure bookkeeping: the shell (``autopilot.app``, or a test harness) owns sockets and clocks.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable

from pymavlink.dialects.v20 import common as mavlink

from autopilot.commander.modes import FlightMode, decode_custom_mode, mode_from_px4, mode_from_standard
from autopilot.mavlink.validate import integral

__all__ = ["ScheduleGate", "DEFERRABLE", "HOLD_BACKOFF_RESET_S", "urgent", "source_of"]

M = mavlink
#: Messages that take effect at the end of a scheduled offboard stream.
DEFERRABLE = frozenset({M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT,
                        M.MAVLINK_MSG_ID_SET_MODE})
#: Commands executed on receipt whatever the schedule (design.md §6.3).
_URGENT_COMMANDS = frozenset({M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                              M.MAV_CMD_DO_FLIGHTTERMINATION})
_DOWN_MODES = (FlightMode.LAND, FlightMode.RTL)
#: Wall time without a hold running out after which holds get their full length again [s].
HOLD_BACKOFF_RESET_S = 10.0


def source_of(msg, peer: Hashable) -> tuple:
    """A sender's identity: its peer address with the frame's sysid and compid."""
    return (peer, msg.get_srcSystem(), msg.get_srcComponent())


def _px4_mode(main, sub) -> FlightMode | None:
    m, s = integral(main, 0, 255), integral(sub, 0, 255)
    return None if m is None or s is None else mode_from_px4(m, s)


def urgent(msg) -> bool:
    """Is ``msg`` a command that brings the vehicle down, home or off (never deferred)?"""
    kind = msg.get_msgId()
    if kind == M.MAVLINK_MSG_ID_SET_MODE:
        return mode_from_px4(*decode_custom_mode(msg.custom_mode)) in _DOWN_MODES
    cmd = msg.command
    if cmd in _URGENT_COMMANDS:
        return True
    if cmd == M.MAV_CMD_COMPONENT_ARM_DISARM:
        return msg.param1 == 0.0
    if cmd == M.MAV_CMD_DO_SET_MODE:
        return _px4_mode(msg.param2, msg.param3) in _DOWN_MODES
    if cmd == M.MAV_CMD_DO_SET_STANDARD_MODE:
        std = integral(msg.param1, 0, 255)
        return std is not None and mode_from_standard(std) in _DOWN_MODES
    return False


class ScheduleGate:
    """Deferred commands and the hold decision for one vehicle.

    Parameters
    ----------
    vehicle : has ``offboard_scheduled_until_us`` and ``awaiting_setpoints(t_us)``.
    owner : returns the source (:func:`source_of`) that owns the offboard stream, or None.
    """

    def __init__(self, vehicle, owner: Callable[[], tuple | None] = lambda: None):
        self.vehicle = vehicle
        self.owner = owner
        self.deferred: list = []
        self._gave_up: int | None = None
        self._give_ups = 0                      # holds that ran out, for the back-off
        self._last_give_up_s: float | None = None

    def defer(self, msg, peer, now_us: int) -> bool:
        """Keep ``msg`` for later if it is a command from the stream's owner, the schedule runs
        ahead of ``now_us`` and it is not :func:`urgent`."""
        until = self.vehicle.offboard_scheduled_until_us
        if msg.get_msgId() not in DEFERRABLE or until is None or until <= now_us:
            return False
        if source_of(msg, peer) != self.owner() or urgent(msg):
            return False
        self.deferred.append((msg, peer))
        return True

    def due(self, t_us: int) -> list:
        """The deferred commands to execute before stepping ``t_us`` (the step lies past the
        schedule), oldest first; they are removed."""
        if not self.deferred:
            return []
        until = self.vehicle.offboard_scheduled_until_us
        if until is not None and t_us <= until:
            return []
        out, self.deferred = self.deferred, []
        return out

    def holding(self, t_us: int) -> bool:
        """Should step ``t_us`` wait for the ground station? False after :meth:`give_up` until
        a new scheduled setpoint arrives (a script that stopped costs one wait, not one per step)."""
        v = self.vehicle
        return v.awaiting_setpoints(t_us) and self._gave_up != v.offboard_scheduled_until_us

    def hold_limit_s(self, wall_s: float, full_s: float) -> float:
        """The wall time the next hold may last: ``full_s``, halved for every hold that ran out
        (:meth:`give_up`) without :data:`HOLD_BACKOFF_RESET_S` of wall time since the last one.

        A stream owner that schedules a little ahead and then falls silent, again and again,
        would otherwise stop the clock ``full_s`` per schedule end; with the back-off all its
        holds together last at most ``2 * full_s`` per :data:`HOLD_BACKOFF_RESET_S` of quiet, and
        a script that stopped once still gets the whole first wait (design.md §6.3)."""
        if self._last_give_up_s is not None and wall_s - self._last_give_up_s > HOLD_BACKOFF_RESET_S:
            self._give_ups = 0
        return 0.0 if self._give_ups >= 30 else full_s / 2.0 ** self._give_ups

    def give_up(self, wall_s: float | None = None) -> None:
        """The wall-clock wait ran out (at ``wall_s``, for the back-off of :meth:`hold_limit_s`):
        step on."""
        self._gave_up = self.vehicle.offboard_scheduled_until_us
        if wall_s is not None:
            self._give_ups += 1
            self._last_give_up_s = wall_s
