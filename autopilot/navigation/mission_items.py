"""Mission plans: the item type, its upload check and the on-board store (design.md §6.2).

Follows the mavlink.io mission protocol and the MAV_CMD definitions of common.xml.

* :class:`MissionItem` — one ``MISSION_ITEM_INT``, field for field (x/y are the int32 wire values:
  lat/lon·1e7 in global frames, metres·1e4 in MAV_FRAME_LOCAL_NED). Float fields are rounded to
  float32 on construction, so what is stored is exactly what went over the wire and a download
  returns exactly what was uploaded. Equality treats NaN == NaN (yaw NaN is common).
* :func:`validate_item` — the upload-time check, giving the MAV_MISSION_RESULT to answer with
  (the supported commands and their meaning are listed in :mod:`autopilot.navigation.mission`).
* :func:`item_target_W` — an item's position in the paper W frame.
* :class:`MissionStore` — the plans on the vehicle, one list per mission type (mission, fence,
  rally; only the mission is executed, fence and rally are stored and returned on download), the
  current item, and the mission state reported in MISSION_CURRENT.

Frames for NAV items: MAV_FRAME_GLOBAL(_INT) (altitude AMSL), MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
(altitude above home) and MAV_FRAME_LOCAL_NED (x north, y east, z down about home, metres). In a
MISSION_ITEM_INT x/y are always the scaled integers (global: degrees·1e7, also for the non-INT
global frame numbers, as PX4 and ArduPilot read them); a legacy MISSION_ITEM (float x/y) is scaled
on arrival. DO items take any frame (normally MAV_FRAME_MISSION).

Conversions to the paper W frame (x north, y west, z up) use :class:`autopilot.model.geo.Home` and
:func:`autopilot.model.frames.w_from_ned` (design.md §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.model.frames import w_from_ned
from autopilot.model.geo import Home
from autopilot.params.store import ParamStore

__all__ = [
    "MissionItem", "MissionStore", "ItemError", "validate_item", "item_target_W", "SUPPORTED_MISSION_TYPES",
    "NAV_COMMANDS", "DO_COMMANDS", "NAV_FRAMES", "GLOBAL_FRAMES", "RELATIVE_FRAMES", "FENCE_COMMANDS",
    "RALLY_COMMANDS", "LAT_LON_SCALE", "LOCAL_XY_SCALE", "NO_CHANGE_SPEED", "DEFAULT_SPEED",
]

M = mavlink
LAT_LON_SCALE = 1e7  # MISSION_ITEM_INT x/y in global frames: degrees * 1e7
LOCAL_XY_SCALE = 1e4  # MISSION_ITEM_INT x/y in local frames: metres * 1e4

NAV_COMMANDS = frozenset({M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
                          M.MAV_CMD_NAV_RETURN_TO_LAUNCH})
DO_COMMANDS = frozenset({M.MAV_CMD_DO_CHANGE_SPEED})
GLOBAL_FRAMES = frozenset({M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT})
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
NAV_FRAMES = GLOBAL_FRAMES | RELATIVE_FRAMES | {M.MAV_FRAME_LOCAL_NED}
FENCE_COMMANDS = frozenset({
    M.MAV_CMD_NAV_FENCE_RETURN_POINT, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION})
RALLY_COMMANDS = frozenset({M.MAV_CMD_NAV_RALLY_POINT})
SUPPORTED_MISSION_TYPES = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY)
NO_CHANGE_SPEED, DEFAULT_SPEED = -1.0, -2.0  # DO_CHANGE_SPEED param2 sentinels (common.xml)
_XY_OPTIONAL = frozenset({M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH})


class ItemError(ValueError):
    """A mission item that cannot be represented; ``result`` is the MAV_MISSION_RESULT to answer."""

    def __init__(self, result: int, message: str):
        super().__init__(message)
        self.result = result


def _f32(x: float) -> float:
    return float(np.float32(x))


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@dataclass(frozen=True, eq=False)
class MissionItem:
    """One mission item exactly as MISSION_ITEM_INT carries it (see the module docstring)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = M.MAV_MISSION_TYPE_MISSION

    def __post_init__(self):
        for name in ("param1", "param2", "param3", "param4", "z"):
            object.__setattr__(self, name, _f32(getattr(self, name)))
        for name in ("seq", "frame", "command", "current", "autocontinue", "x", "y", "mission_type"):
            object.__setattr__(self, name, int(getattr(self, name)))

    def _key(self) -> tuple:
        return (self.seq, self.frame, self.command, self.current, self.autocontinue, self.x, self.y,
                self.mission_type)

    def __eq__(self, other) -> bool:
        if not isinstance(other, MissionItem):
            return NotImplemented
        floats = ("param1", "param2", "param3", "param4", "z")
        return self._key() == other._key() and all(_same(getattr(self, f), getattr(other, f)) for f in floats)

    def __hash__(self) -> int:
        return hash(self._key())

    def with_seq(self, seq: int) -> MissionItem:
        return MissionItem(seq, self.frame, self.command, self.current, self.autocontinue, self.param1,
                           self.param2, self.param3, self.param4, self.x, self.y, self.z, self.mission_type)

    @classmethod
    def from_msg(cls, msg) -> MissionItem:
        """From a MISSION_ITEM_INT, or a legacy MISSION_ITEM (float x/y, scaled here).

        A legacy item's NaN x/y ("not given") becomes 0 for NAV_TAKEOFF/NAV_LAND/NAV_RETURN_TO_LAUNCH
        (their x/y = 0 means "here") and for non-positional frames; elsewhere it raises
        :class:`ItemError` with the MAV_MISSION_RESULT to answer.
        """
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            here_ok = msg.command in _XY_OPTIONAL or msg.frame not in NAV_FRAMES
            for value, result in ((x, M.MAV_MISSION_INVALID_PARAM5_X), (y, M.MAV_MISSION_INVALID_PARAM6_Y)):
                if not math.isfinite(value) and not here_ok:
                    raise ItemError(result, f"item {msg.seq}: x/y must be finite")
            x, y = (v if math.isfinite(v) else 0.0 for v in (x, y))
            scale = 1.0
            if msg.frame in GLOBAL_FRAMES | RELATIVE_FRAMES:
                scale = LAT_LON_SCALE
            elif msg.frame == M.MAV_FRAME_LOCAL_NED:
                scale = LOCAL_XY_SCALE
            x, y = round(x * scale), round(y * scale)
        return cls(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                   autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                   param4=msg.param4, x=x, y=y, z=msg.z, mission_type=getattr(msg, "mission_type", 0))

    def to_msg(self, target_system: int, target_component: int,
               current: int | None = None) -> mavlink.MAVLink_mission_item_int_message:
        """As MISSION_ITEM_INT (``current`` overrides the stored flag, for downloads)."""
        return mavlink.MAVLink_mission_item_int_message(
            target_system, target_component, self.seq, self.frame, self.command,
            self.current if current is None else current, self.autocontinue, self.param1, self.param2,
            self.param3, self.param4, self.x, self.y, self.z, self.mission_type)


_PARAM_RESULTS = (M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM2, M.MAV_MISSION_INVALID_PARAM3,
                  M.MAV_MISSION_INVALID_PARAM4)
_FENCE_VERTICES = frozenset({M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION})
_FENCE_CIRCLES = frozenset({M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION})
#: Largest polygon a fence vertex may announce (param1), and circle radius (param1) [m].
MAX_FENCE_VERTICES = 65535
MAX_FENCE_RADIUS_M = 1e6


def _position_result(item: MissionItem) -> int:
    """A positional item's frame and x/y/z, as for a waypoint: a NAV frame, lat/lon on the Earth
    (global frames), z finite."""
    if item.frame not in NAV_FRAMES:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    if item.frame != M.MAV_FRAME_LOCAL_NED:
        if abs(item.x) > 90 * LAT_LON_SCALE:
            return M.MAV_MISSION_INVALID_PARAM5_X
        if abs(item.y) > 180 * LAT_LON_SCALE:
            return M.MAV_MISSION_INVALID_PARAM6_Y
    if not math.isfinite(item.z):
        return M.MAV_MISSION_INVALID_PARAM7
    return M.MAV_MISSION_ACCEPTED


def _no_infinite_params(item: MissionItem, n: int = 4) -> int:
    """MAV_MISSION_INVALID_PARAMk for the first of param1..param``n`` that is ±inf (NaN, "not
    given", passes)."""
    for k, v in enumerate((item.param1, item.param2, item.param3, item.param4)[:n]):
        if math.isinf(v):
            return _PARAM_RESULTS[k]
    return M.MAV_MISSION_ACCEPTED


def _validate_fence_or_rally(item: MissionItem, commands: frozenset) -> int:
    """A fence or rally item: its command, its position as a waypoint's, and its params finite
    where they mean something (a polygon's vertex count a whole number >= 3, a circle's radius
    > 0), never ±inf elsewhere."""
    if item.command not in commands:
        return M.MAV_MISSION_UNSUPPORTED
    result = _position_result(item)
    if result != M.MAV_MISSION_ACCEPTED:
        return result
    if item.command in _FENCE_VERTICES:
        n = item.param1
        if not (math.isfinite(n) and n == int(n) and 3 <= n <= MAX_FENCE_VERTICES):
            return M.MAV_MISSION_INVALID_PARAM1
    elif item.command in _FENCE_CIRCLES:
        if not (math.isfinite(item.param1) and 0 < item.param1 <= MAX_FENCE_RADIUS_M):
            return M.MAV_MISSION_INVALID_PARAM1
    return _no_infinite_params(item)


def validate_item(item: MissionItem, mission_type: int) -> int:
    """The MAV_MISSION_RESULT for one uploaded item: MAV_MISSION_ACCEPTED or the reason it is refused
    (design.md §6.3: every mission type's positions are checked as a waypoint's)."""
    if item.mission_type != mission_type:
        return M.MAV_MISSION_ERROR
    if mission_type == M.MAV_MISSION_TYPE_FENCE:
        return _validate_fence_or_rally(item, FENCE_COMMANDS)
    if mission_type == M.MAV_MISSION_TYPE_RALLY:
        return _validate_fence_or_rally(item, RALLY_COMMANDS)
    if item.command in DO_COMMANDS:
        if item.command == M.MAV_CMD_DO_CHANGE_SPEED:
            if item.param1 not in (M.SPEED_TYPE_AIRSPEED, M.SPEED_TYPE_GROUNDSPEED):
                return M.MAV_MISSION_INVALID_PARAM1
            if not (item.param2 > 0 or item.param2 in (NO_CHANGE_SPEED, DEFAULT_SPEED)):
                return M.MAV_MISSION_INVALID_PARAM2
        return M.MAV_MISSION_ACCEPTED
    if item.command not in NAV_COMMANDS:
        return M.MAV_MISSION_UNSUPPORTED
    if item.frame not in NAV_FRAMES:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command == M.MAV_CMD_NAV_WAYPOINT:
        if not (math.isfinite(item.param1) and item.param1 >= 0):
            return M.MAV_MISSION_INVALID_PARAM1
        if not (math.isfinite(item.param2) and item.param2 >= 0):
            return M.MAV_MISSION_INVALID_PARAM2
    if item.command != M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        result = _no_infinite_params(item)  # e.g. NAV_TAKEOFF's pitch, NAV_LAND's abort altitude
        if result == M.MAV_MISSION_ACCEPTED:
            result = _position_result(item)
        return result
    return M.MAV_MISSION_ACCEPTED


def item_target_W(item: MissionItem, home: Home) -> np.ndarray:
    """The item's x/y/z as a W-frame position [m] (z up, about home; design.md §2)."""
    if item.frame == M.MAV_FRAME_LOCAL_NED:
        ned = (item.x / LOCAL_XY_SCALE, item.y / LOCAL_XY_SCALE, item.z)
    else:
        n, e, _ = home.to_local(item.x / LAT_LON_SCALE, item.y / LAT_LON_SCALE, home.alt_m)
        down = -(item.z - home.alt_m) if item.frame in GLOBAL_FRAMES else -item.z
        ned = (n, e, down)
    return w_from_ned(ned)


@dataclass
class MissionStore:
    """The plans on the vehicle (one per mission type) and the mission's current item and state.

    ``plan_version`` increases whenever a plan is replaced or cleared, ``current_version`` when
    the current item is set from outside (MISSION_SET_CURRENT, DO_SET_MISSION_CURRENT); the
    executor watches both. ``state`` is a MISSION_STATE value for MISSION_CURRENT. Not persisted.
    ``max_items`` (MIS_MAX_ITEMS via :meth:`from_params`) bounds uploads; 65535 is the protocol's.
    """

    max_items: int = 65535
    plans: dict[int, tuple[MissionItem, ...]] = field(
        default_factory=lambda: {t: () for t in SUPPORTED_MISSION_TYPES})
    current_seq: int = 0
    state: int = M.MISSION_STATE_NO_MISSION
    plan_version: int = 0
    current_version: int = 0

    @classmethod
    def from_params(cls, params: ParamStore) -> MissionStore:
        """A store bounded by MIS_MAX_ITEMS, which applies to the next upload as soon as it is set
        (a plan already on board stays)."""
        store = cls(max_items=int(params["MIS_MAX_ITEMS"]))

        def on_change(name: str, value: float) -> None:
            if name == "MIS_MAX_ITEMS":
                store.max_items = int(value)

        params.on_change(on_change)
        return store

    def items(self, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> tuple[MissionItem, ...]:
        return self.plans[mission_type]

    def count(self, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> int:
        return len(self.plans[mission_type])

    def replace(self, items, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> None:
        """Install a complete plan (items numbered 0..n-1); the mission restarts at item 0."""
        items = tuple(items)
        if [it.seq for it in items] != list(range(len(items))):
            raise ValueError("mission items must be numbered 0..n-1 in order")
        if len(items) > self.max_items:
            raise ValueError(f"{len(items)} items exceed the limit of {self.max_items}")
        self.plans[mission_type] = items
        if mission_type == M.MAV_MISSION_TYPE_MISSION:
            self.current_seq = 0
            self.state = M.MISSION_STATE_NOT_STARTED if items else M.MISSION_STATE_NO_MISSION
        self.plan_version += 1

    def clear(self, mission_type: int = M.MAV_MISSION_TYPE_MISSION) -> None:
        """Remove a plan; ``MAV_MISSION_TYPE_ALL`` removes every plan."""
        types = SUPPORTED_MISSION_TYPES if mission_type == M.MAV_MISSION_TYPE_ALL else (mission_type,)
        for t in types:
            self.replace((), t)

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current item (from a ground station); False if out of range."""
        if not 0 <= seq < self.count():
            return False
        self.current_seq = seq
        if self.state == M.MISSION_STATE_COMPLETE:
            self.state = M.MISSION_STATE_PAUSED
        self.current_version += 1
        return True

    def reset(self) -> None:
        """DO_SET_MISSION_CURRENT param2 = 1: a completed mission becomes resumable."""
        if self.state == M.MISSION_STATE_COMPLETE:
            self.state = M.MISSION_STATE_PAUSED
        self.current_version += 1
