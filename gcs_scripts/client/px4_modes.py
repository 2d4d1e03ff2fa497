"""PX4 custom modes as a ground station names, encodes and decodes them (docs/mavlink.md "Modes").

HEARTBEAT ``custom_mode = main_mode << 16 | sub_mode << 24`` (PX4 ``px4_custom_mode.h``), the
numbers MAVSDK, QGroundControl and mavros use for every non-ArduPilot autopilot. This table is
the ground station's own, independent of ``autopilot.commander.modes``, so the client cross-checks the
autopilot's encoding instead of sharing it.
"""

from __future__ import annotations

__all__ = ["PX4_MODES", "custom_mode_of", "mode_name"]

#: PX4 custom modes: name -> (main_mode, sub_mode) (px4_custom_mode.h).
PX4_MODES: dict[str, tuple[int, int]] = {
    "MANUAL": (1, 0),
    "ALTCTL": (2, 0),
    "POSCTL": (3, 0),
    "READY": (4, 1),
    "TAKEOFF": (4, 2),
    "LOITER": (4, 3),
    "MISSION": (4, 4),
    "RTL": (4, 5),
    "LAND": (4, 6),
    "ACRO": (5, 0),
    "OFFBOARD": (6, 0),
    "STABILIZED": (7, 0),
}
_ALIASES = {"HOLD": "LOITER", "POSITION": "POSCTL", "AUTO": "MISSION"}


def custom_mode_of(name: str) -> int:
    """PX4 custom_mode word of a mode name (case-insensitive; HOLD = LOITER)."""
    key = _ALIASES.get(name.upper(), name.upper())
    if key not in PX4_MODES:
        raise ValueError(f"unknown mode {name!r}; known: {', '.join(sorted(PX4_MODES))}")
    main, sub = PX4_MODES[key]
    return (main << 16) | (sub << 24)


def mode_name(custom_mode: int) -> str:
    """Name of a PX4 custom_mode word ("UNKNOWN(0x...)" if not one of :data:`PX4_MODES`)."""
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    for name, (m, s) in PX4_MODES.items():
        if m == main and (s == sub or (s == 0 and main != 4)):
            return name
    return f"UNKNOWN(0x{custom_mode:08x})"
