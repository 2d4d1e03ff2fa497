"""Failure units and types, shared by the plant that injects them and the autopilot that relays
MAV_CMD_INJECT_FAILURE (design.md §3.9; MAVLink's FAILURE_UNIT and FAILURE_TYPE enums).

Names are MAVLink's without their prefixes (``motor`` for FAILURE_UNIT_SYSTEM_MOTOR, ``vio`` for
FAILURE_UNIT_SENSOR_VIO, ``stuck`` for FAILURE_TYPE_STUCK); ``blade`` (a blade pitch) has no
MAVLink unit and is injected from the plant's command line only.
"""

from __future__ import annotations

__all__ = ["UNITS", "TYPES", "SUPPORTED", "ACTUATOR_UNITS", "SENSOR_UNITS", "MAV_UNITS", "unit_of_mav",
           "type_of_mav", "mav_of_unit", "mav_of_type"]

#: Units and their instances (motor 1 left main, 2 tail, 3 right main; servo 1, 3 the tilts).
UNITS: dict[str, tuple[int, ...]] = {
    "motor": (1, 2, 3), "servo": (1, 3), "blade": (1, 2, 3),
    "gyro": (1,), "accel": (1,), "mag": (1,), "baro": (1,), "vio": (1,), "gps": (1,),
}
ACTUATOR_UNITS = ("motor", "servo", "blade")
SENSOR_UNITS = ("gyro", "accel", "mag", "baro", "vio", "gps")
#: FAILURE_TYPE names in the enum's order (0 ok ... 7 intermittent).
TYPES = ("ok", "off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent")
_SENSOR_TYPES = frozenset({"off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent"})
#: the IMU's sample is the lockstep's tick (its stamp is the frame's time), so a late IMU is a
#: late frame, the link's latency, not a sensor failure: ``delayed`` has no meaning for it
_IMU_TYPES = _SENSOR_TYPES - {"delayed"}
_ACTUATOR_TYPES = frozenset({"stuck", "wrong", "slow", "delayed"})
#: The unit x type pairs that have a meaning here (any other is refused; design.md §3.9).
SUPPORTED: dict[str, frozenset[str]] = {
    "motor": _ACTUATOR_TYPES | {"off"}, "servo": _ACTUATOR_TYPES, "blade": _ACTUATOR_TYPES,
    **{u: _IMU_TYPES if u in ("gyro", "accel") else _SENSOR_TYPES for u in SENSOR_UNITS},
}
#: FAILURE_UNIT value -> unit name (the units this vehicle has).
MAV_UNITS = {0: "gyro", 1: "accel", 2: "mag", 3: "baro", 4: "gps", 6: "vio", 101: "motor", 102: "servo"}
_MAV_OF_UNIT = {v: k for k, v in MAV_UNITS.items()}


def unit_of_mav(value: int) -> str | None:
    """The unit of a FAILURE_UNIT value, None if this vehicle has no such unit."""
    return MAV_UNITS.get(int(value))


def type_of_mav(value: int) -> str | None:
    """The type of a FAILURE_TYPE value, None if out of the enum."""
    v = int(value)
    return TYPES[v] if 0 <= v < len(TYPES) else None


def mav_of_unit(unit: str) -> int | None:
    return _MAV_OF_UNIT.get(unit)


def mav_of_type(ftype: str) -> int:
    return TYPES.index(ftype)
