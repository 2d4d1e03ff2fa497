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

__all__ = ["ScheduleGate", "DEFERRABLE", "urgent", "source_of"]

M = mavlink
#: Messages that take effect at the end of a scheduled offboard stream.
DEFERRABLE = frozenset({M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT,
                        M.MAVLINK_MSG_ID_SET_MODE})
#: Commands executed on receipt whatever the schedule (design.md §6.3).
_URGENT_COMMANDS = frozenset({M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                              M.MAV_CMD_DO_FLIGHTTERMINATION})
_DOWN_MODES = (FlightMode.LAND, FlightMode.RTL)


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

    def give_up(self) -> None:
        """The wall-clock wait ran out: step on."""
        self._gave_up = self.vehicle.offboard_scheduled_until_us
