"""Flight modes and their MAVLink encodings (design.md §6.2; docs/mavlink.md "Modes").

The HEARTBEAT ``custom_mode`` uses PX4's layout (``src/modules/commander/px4_custom_mode.h``)::

    union px4_custom_mode { struct { uint16_t reserved; uint8_t main_mode; uint8_t sub_mode; };
                            uint32_t data; };

so on the (little-endian) wire ``custom_mode = main_mode << 16 | sub_mode << 24``. MAVSDK decodes
modes that way for every autopilot that is not ArduPilot, and sets them with
MAV_CMD_DO_SET_MODE(param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED [| SAFETY_ARMED], param2 = main,
param3 = sub). The numbers are PX4's for the equivalent modes.

The standard-modes microservice (AVAILABLE_MODES, CURRENT_MODE, MAV_CMD_DO_SET_STANDARD_MODE)
maps each mode to a MAV_STANDARD_MODE where one exists; per the spec, a standard mode's
AVAILABLE_MODES ``mode_name`` is left empty and only non-standard modes carry a name.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

__all__ = [
    "MainMode",
    "AutoSubMode",
    "FlightMode",
    "ModeInfo",
    "MODE_TABLE",
    "encode_custom_mode",
    "decode_custom_mode",
    "mode_info",
    "mode_from_px4",
    "mode_from_custom_mode",
    "mode_from_standard",
    "base_mode_flags",
]


class MainMode(enum.IntEnum):
    """PX4_CUSTOM_MAIN_MODE."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class AutoSubMode(enum.IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


def encode_custom_mode(main: int, sub: int) -> int:
    """PX4 ``px4_custom_mode.data`` from main and sub mode (each 0..255)."""
    if not (0 <= main <= 0xFF and 0 <= sub <= 0xFF):
        raise ValueError(f"main/sub mode out of range: {main}, {sub}")
    return (int(main) << 16) | (int(sub) << 24)


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) from a PX4 ``custom_mode``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


class FlightMode(enum.Enum):
    """The modes this autopilot flies; the value is the PX4 (main, sub) pair."""

    POSCTL = (MainMode.POSCTL, 0)
    TAKEOFF = (MainMode.AUTO, AutoSubMode.TAKEOFF)
    LOITER = (MainMode.AUTO, AutoSubMode.LOITER)
    MISSION = (MainMode.AUTO, AutoSubMode.MISSION)
    RTL = (MainMode.AUTO, AutoSubMode.RTL)
    LAND = (MainMode.AUTO, AutoSubMode.LAND)
    OFFBOARD = (MainMode.OFFBOARD, 0)

    @property
    def main(self) -> int:
        return int(self.value[0])

    @property
    def sub(self) -> int:
        return int(self.value[1])

    @property
    def custom_mode(self) -> int:
        return encode_custom_mode(self.main, self.sub)

    @property
    def is_auto(self) -> bool:
        return self.main == MainMode.AUTO


@dataclass(frozen=True)
class ModeInfo:
    """One AVAILABLE_MODES entry."""

    mode: FlightMode
    standard_mode: int
    name: str  # PX4 display name (sent only for non-standard modes)


#: AVAILABLE_MODES order (mode_index = position + 1).
MODE_TABLE: tuple[ModeInfo, ...] = (
    ModeInfo(FlightMode.POSCTL, mavlink.MAV_STANDARD_MODE_POSITION_HOLD, "Position"),
    ModeInfo(FlightMode.LOITER, mavlink.MAV_STANDARD_MODE_NON_STANDARD, "Hold"),
    ModeInfo(FlightMode.TAKEOFF, mavlink.MAV_STANDARD_MODE_TAKEOFF, "Takeoff"),
    ModeInfo(FlightMode.LAND, mavlink.MAV_STANDARD_MODE_LAND, "Land"),
    ModeInfo(FlightMode.RTL, mavlink.MAV_STANDARD_MODE_SAFE_RECOVERY, "Return"),
    ModeInfo(FlightMode.MISSION, mavlink.MAV_STANDARD_MODE_MISSION, "Mission"),
    ModeInfo(FlightMode.OFFBOARD, mavlink.MAV_STANDARD_MODE_NON_STANDARD, "Offboard"),
)
_BY_MODE = {m.mode: m for m in MODE_TABLE}


def mode_info(mode: FlightMode) -> ModeInfo:
    return _BY_MODE[mode]


def mode_from_px4(main: int, sub: int) -> FlightMode | None:
    """The FlightMode for a PX4 (main, sub) pair, or None if this autopilot lacks it.

    PX4 ignores the sub mode outside AUTO; so do we (POSCTL sub modes ORBIT/SLOW are not
    flown, so only sub 0 is accepted for POSCTL; any sub is accepted for OFFBOARD).
    """
    main, sub = int(main), int(sub)
    if main == MainMode.OFFBOARD:
        return FlightMode.OFFBOARD
    if main == MainMode.POSCTL:
        return FlightMode.POSCTL if sub == 0 else None
    if main == MainMode.AUTO:
        for m in FlightMode:
            if m.main == MainMode.AUTO and m.sub == sub:
                return m
    return None


def mode_from_custom_mode(custom_mode: int) -> FlightMode | None:
    return mode_from_px4(*decode_custom_mode(custom_mode))


def mode_from_standard(standard_mode: int) -> FlightMode | None:
    """The FlightMode for a MAV_STANDARD_MODE, or None (NON_STANDARD or not flown)."""
    if int(standard_mode) == mavlink.MAV_STANDARD_MODE_NON_STANDARD:
        return None
    for m in MODE_TABLE:
        if m.standard_mode == int(standard_mode):
            return m.mode
    return None


def base_mode_flags(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT ``base_mode`` as PX4 fills it: CUSTOM_MODE_ENABLED always, SAFETY_ARMED when
    armed, STABILIZE + GUIDED for every mode here (all are position-controlled), AUTO for
    AUTO.* modes."""
    flags = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
             | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED)
    if mode.is_auto:
        flags |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return flags
