"""What the commander reports each vehicle step: :class:`VehicleOutput` (the reference handed
to the flight core, mode, arming, landed and failsafe state) and its :class:`VehicleEvent` list
(STATUSTEXT-worthy events). Read by the flight core and the telemetry services."""

from __future__ import annotations

from dataclasses import dataclass

from autopilot.commander.modes import FlightMode
from autopilot.model.datatypes import Reference

__all__ = ["VehicleOutput", "VehicleEvent"]


@dataclass(frozen=True)
class VehicleEvent:
    """A STATUSTEXT-worthy event; ``severity`` is a MAV_SEVERITY."""

    severity: int
    text: str

    def __str__(self) -> str:
        return self.text


@dataclass(slots=True)
class VehicleOutput:
    """One step's result. ``ref`` None means motors off/idle (disarmed, or armed on the ground)."""

    time_us: int
    armed: bool
    ref: Reference | None
    mode: FlightMode
    intended_mode: FlightMode  # last mode commanded by a user (CURRENT_MODE.intended_custom_mode)
    landed: bool
    landed_state: int  # MAV_LANDED_STATE
    events: tuple[VehicleEvent, ...]
    prearm_ok: bool
    prearm_failures: tuple[str, ...]
    failsafe_active: bool
    failsafes: tuple[str, ...]  # active failsafe conditions (autopilot.commander.failsafe.CONDITIONS)
    mission_step: object | None = None  # the MissionStep of this step in AUTO.MISSION
