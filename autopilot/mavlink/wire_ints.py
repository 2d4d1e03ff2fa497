"""Floats to MAVLink integer fields that always pack (design.md §6.3 "Hostile input").

A value that does not fit its field is clamped to the field's range; a value that is not a
number (NaN, ±inf where the field cannot saturate meaningfully) becomes the message's "unknown"
value where its definition has one, else 0. In range, each function is ``round(x)``, so a
finite in-range value packs exactly as before.

The generic net for any message is :func:`autopilot.mavlink.fastpack.packable`; these are the
per-field conversions of the telemetry and HIL encoders.
"""

from __future__ import annotations

import math

__all__ = ["INT16_MAX", "INT32_MAX", "UINT16_MAX", "UINT32_MAX", "UINT64_MAX", "FLOAT32_MAX", "i16", "i32",
           "u16", "u64", "field_value", "FIELD_RANGES"]

INT16_MAX = 32767
INT32_MAX = 2_147_483_647
UINT16_MAX = 65535
UINT32_MAX = 4_294_967_295
UINT64_MAX = 18_446_744_073_709_551_615
FLOAT32_MAX = 3.4028234663852886e38

#: (min, max) of each MAVLink integer type.
FIELD_RANGES = {
    "int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, INT16_MAX), "uint16_t": (0, UINT16_MAX),
    "int32_t": (-INT32_MAX - 1, INT32_MAX), "uint32_t": (0, UINT32_MAX),
    "int64_t": (-(2 ** 63), 2 ** 63 - 1), "uint64_t": (0, UINT64_MAX),
}


def _clamp(x: float, lo: int, hi: int, unknown: int) -> int:
    if lo <= x <= hi:
        return round(x)
    if x != x:  # NaN
        return unknown
    return hi if x > hi else lo


def i16(x: float, unknown: int = 0) -> int:
    """int16 field (velocities in cm/s, accelerations in mG): clamped; NaN -> ``unknown``."""
    return _clamp(x, -INT16_MAX, INT16_MAX, unknown)


def i32(x: float, unknown: int = 0) -> int:
    """int32 field (degE7, mm): clamped; NaN -> ``unknown``."""
    return _clamp(x, -INT32_MAX, INT32_MAX, unknown)


def u16(x: float, unknown: int = UINT16_MAX) -> int:
    """uint16 field: clamped to [0, 65534] (65535 is the usual "unknown"); NaN -> ``unknown``."""
    return _clamp(x, 0, UINT16_MAX - 1, unknown)


def u64(x: int) -> int:
    """uint64 time field: an integer clamped to [0, 2**64 - 1]."""
    return x if 0 <= x <= UINT64_MAX else (0 if x < 0 else UINT64_MAX)


def field_value(x, ftype: str):
    """Any value as something a MAVLink field of type ``ftype`` packs (the generic net,
    :func:`autopilot.mavlink.fastpack.packable`): integers clamped to the type's range (NaN or
    not a number: 0), float32 beyond its range saturated to ±inf (what a float32 conversion
    gives), doubles as floats (not a number: NaN)."""
    rng = FIELD_RANGES.get(ftype)
    try:
        v = float(x) if rng is None or not isinstance(x, int) else x
    except (TypeError, ValueError, OverflowError):
        return math.nan if rng is None else 0
    if rng is None:
        if ftype == "float" and math.isfinite(v) and abs(v) > FLOAT32_MAX:
            return math.copysign(math.inf, v)
        return v
    lo, hi = rng
    if isinstance(v, int):
        return min(max(v, lo), hi)
    return _clamp(v, lo, hi, 0)
