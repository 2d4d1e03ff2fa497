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

Pure bookkeeping: the shell (``autopilot.app``, or a test harness) owns sockets and clocks.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["ScheduleGate", "DEFERRABLE"]

#: Messages that take effect at the end of a scheduled offboard stream.
DEFERRABLE = frozenset({mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_COMMAND_INT,
                        mavlink.MAVLINK_MSG_ID_SET_MODE})


class ScheduleGate:
    """Deferred commands and the hold decision for one vehicle.

    Parameters
    ----------
    vehicle : has ``offboard_scheduled_until_us`` and ``awaiting_setpoints(t_us)``.
    """

    def __init__(self, vehicle):
        self.vehicle = vehicle
        self.deferred: list = []
        self._gave_up: int | None = None

    def defer(self, msg, peer, now_us: int) -> bool:
        """Keep ``msg`` for later if it is a command and the schedule runs ahead of ``now_us``."""
        until = self.vehicle.offboard_scheduled_until_us
        if msg.get_msgId() not in DEFERRABLE or until is None or until <= now_us:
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
