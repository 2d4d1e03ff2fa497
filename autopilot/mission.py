"""Missions: the item type, the on-board store and the executor (DESIGN §6.2, mavlink.io mission protocol).

* :class:`MissionItem` — one ``MISSION_ITEM_INT``, field for field (x/y are the int32 wire values:
  lat/lon·1e7 in global frames, metres·1e4 in MAV_FRAME_LOCAL_NED). Float fields are rounded to
  float32 on construction, so what is stored is exactly what went over the wire and a download
  returns exactly what was uploaded. Equality treats NaN == NaN (yaw NaN is common).
* :class:`MissionStore` — the plans on the vehicle, one list per mission type (mission, fence,
  rally; only the mission is executed, fence and rally are stored and returned on download), the
  current item, and the mission state reported in MISSION_CURRENT.
* :func:`validate_item` — the upload-time check, giving the MAV_MISSION_RESULT to answer with.
* :class:`MissionExecutor` — flies the mission for the Vehicle in AUTO.MISSION, one
  :class:`MissionStep` per control step. Pure: no I/O, no clock (time is ``now_us``).

Supported items (anything else is refused at upload: MAV_MISSION_UNSUPPORTED for the command,
MAV_MISSION_UNSUPPORTED_FRAME for the frame):

=========================  ===================================================================
NAV_WAYPOINT (16)          fly to x/y/z; param1 hold time [s] after reaching; param2 acceptance
                           radius [m] (sphere; 0 -> NAV_ACC_RAD); param3 ignored; param4 yaw
                           [deg, NED, clockwise from north] at the waypoint, NaN -> MIS_YAW_MODE
                           (0 hold the current heading, 1 face the waypoint while farther than the
                           acceptance radius).
NAV_TAKEOFF (22)           climb vertically from where the item starts to altitude z (lat/lon are
                           ignored: the Navig8 takes off straight up); z <= 0 in a relative frame
                           -> MIS_TAKEOFF_ALT; param4 yaw as above. Reached within NAV_ACC_RAD
                           of the altitude.
NAV_LAND (21)              descend at x/y (lat = lon = 0 in a global frame: where the item starts)
                           to the ground altitude z; reached when below z + LNDMC_ALT_GND with
                           |v_z| < LNDMC_Z_VEL_MAX (the vehicle's landed thresholds, without its
                           LNDMC_TRIG_TIME wait, so the item is reported before auto-disarm).
NAV_RETURN_TO_LAUNCH (20)  climb to RTL_RETURN_ALT if lower, fly above home, land there.
DO_CHANGE_SPEED (178)      param1 speed type 0 (air) or 1 (ground) -> horizontal cruise speed
                           param2 [m/s] (-1 no change, -2 back to the vehicle default
                           MPC_XY_CRUISE), clamped to MIS_SPEED_MAX; types 2/3 (climb/descent)
                           are refused (INVALID_PARAM1).
=========================  ===================================================================

Frames for NAV items: MAV_FRAME_GLOBAL(_INT) (altitude AMSL), MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
(altitude above home) and MAV_FRAME_LOCAL_NED (x north, y east, z down about home, metres). In a
MISSION_ITEM_INT x/y are always the scaled integers (global: degrees·1e7, also for the non-INT
global frame numbers, as PX4 and ArduPilot read them); a legacy MISSION_ITEM (float x/y) is scaled
on arrival. DO items take any frame (normally MAV_FRAME_MISSION). ``autocontinue = 0`` holds at the
item once reached until the current item is changed.

Conversions to the paper W frame (x north, y west, z up) use :class:`autopilot.geo.Home` and
:func:`autopilot.frames.w_from_ned`; yaw ψ_W = −yaw_NED (DESIGN §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from autopilot.frames import w_from_ned
from autopilot.geo import Home
from autopilot.mavlink.service import mavlink
from autopilot.params import ParamStore

__all__ = [
    "MissionItem", "MissionStore", "MissionStep", "MissionExecutor", "ItemError", "validate_item",
    "item_target_W", "SUPPORTED_MISSION_TYPES", "NAV_COMMANDS", "DO_COMMANDS", "NAV_FRAMES", "GLOBAL_FRAMES",
    "RELATIVE_FRAMES", "LAT_LON_SCALE", "LOCAL_XY_SCALE",
]

M = mavlink
LAT_LON_SCALE = 1e7  # MISSION_ITEM_INT x/y in global frames: degrees * 1e7
LOCAL_XY_SCALE = 1e4  # MISSION_ITEM_INT x/y in local frames: metres * 1e4
US_PER_S = 1_000_000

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
_NO_CHANGE, _DEFAULT_SPEED = -1.0, -2.0  # DO_CHANGE_SPEED param2 sentinels (common.xml)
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


def validate_item(item: MissionItem, mission_type: int) -> int:
    """The MAV_MISSION_RESULT for one uploaded item: MAV_MISSION_ACCEPTED or the reason it is refused."""
    if item.mission_type != mission_type:
        return M.MAV_MISSION_ERROR
    if mission_type == M.MAV_MISSION_TYPE_FENCE:
        return M.MAV_MISSION_ACCEPTED if item.command in FENCE_COMMANDS else M.MAV_MISSION_UNSUPPORTED
    if mission_type == M.MAV_MISSION_TYPE_RALLY:
        return M.MAV_MISSION_ACCEPTED if item.command in RALLY_COMMANDS else M.MAV_MISSION_UNSUPPORTED
    if item.command in DO_COMMANDS:
        if item.command == M.MAV_CMD_DO_CHANGE_SPEED:
            if item.param1 not in (M.SPEED_TYPE_AIRSPEED, M.SPEED_TYPE_GROUNDSPEED):
                return M.MAV_MISSION_INVALID_PARAM1
            if not (item.param2 > 0 or item.param2 in (_NO_CHANGE, _DEFAULT_SPEED)):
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
        if math.isinf(item.param4):
            return M.MAV_MISSION_INVALID_PARAM4
        if item.frame != M.MAV_FRAME_LOCAL_NED:
            if abs(item.x) > 90 * LAT_LON_SCALE:
                return M.MAV_MISSION_INVALID_PARAM5_X
            if abs(item.y) > 180 * LAT_LON_SCALE:
                return M.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):
            return M.MAV_MISSION_INVALID_PARAM7
    return M.MAV_MISSION_ACCEPTED


def item_target_W(item: MissionItem, home: Home) -> np.ndarray:
    """The item's x/y/z as a W-frame position [m] (z up, about home; DESIGN §2)."""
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
        return cls(max_items=int(params["MIS_MAX_ITEMS"]))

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


@dataclass(frozen=True)
class MissionStep:
    """What the mission asks of the Vehicle at one step (W frame, SI; yaw is ψ_W [rad]).

    target_pos_W : position to hold or fly to, or None (no mission: hold where you are).
    yaw : heading setpoint ψ_W, or None (keep the current one).
    speed : horizontal cruise speed [m/s] for 'fly' set by DO_CHANGE_SPEED; None: the vehicle's
        own default (MPC_XY_CRUISE; its takeoff/land speeds for 'takeoff'/'land').
    action : 'fly' | 'takeoff' | 'land' | 'done'.
    reached : sequence numbers of items completed during this step (for MISSION_ITEM_REACHED).
    current_seq : the item being executed (the last item once done).
    """

    target_pos_W: np.ndarray | None
    yaw: float | None
    speed: float | None
    action: str
    reached: tuple[int, ...]
    current_seq: int


class MissionExecutor:
    """Runs the stored mission item by item (see the module docstring for the item semantics).

    Call :meth:`start` on entering AUTO.MISSION and :meth:`update` every step after. A plan
    replaced or cleared while running restarts at the store's current item (0); a current item
    set from outside jumps there. Starting a completed mission restarts it from item 0.
    """

    def __init__(self, store: MissionStore, home: Home, params: ParamStore):
        self.store = store
        self.home = home
        self.params = params
        self._seq = 0
        self._plan_version = -1
        self._current_version = -1
        self._yaw = 0.0
        self._speed: float | None = None
        self._last_target: np.ndarray | None = None
        self._last_step: MissionStep | None = None
        self._enter_item()

    def has_mission(self) -> bool:
        return self.store.count() > 0

    def start(self, now_us: int, nav) -> None:
        """Begin (or resume) at the store's current item, holding the present heading.

        ``nav`` may be None (no estimate yet): the heading then starts at 0 and the first
        :meth:`update` with a nav state begins the item.
        """
        if self.store.state == M.MISSION_STATE_COMPLETE:
            self.store.current_seq = 0
        self._sync_versions()
        self._seq = self.store.current_seq
        self._yaw = float(nav.euler[2]) if nav is not None else 0.0
        self._speed = None
        self._last_target = np.array(nav.pos_W, dtype=float) if nav is not None else None
        self._last_step = None
        self._enter_item()
        if self.has_mission():
            self.store.state = M.MISSION_STATE_ACTIVE

    def update(self, now_us: int, nav) -> MissionStep:
        """One step: advance over completed items and return what to fly now.

        With ``nav`` None (no estimate) nothing advances: the previous step is repeated.
        """
        step = self._update(now_us, nav)
        self._last_step = step
        return step

    def _update(self, now_us: int, nav) -> MissionStep:
        changed = (self.store.plan_version, self.store.current_version) != (self._plan_version,
                                                                             self._current_version)
        if changed:
            self._sync_versions()
            self._seq = self.store.current_seq
            self._enter_item()
            if self.has_mission():
                self.store.state = M.MISSION_STATE_ACTIVE
        items = self.store.items()
        if not items:
            return MissionStep(None, None, None, "done", (), 0)
        if nav is None:
            last = self._last_step
            if last is None:
                return MissionStep(self._last_target, self._yaw, self._speed, "fly", (), self._seq)
            return MissionStep(last.target_pos_W, last.yaw, last.speed, last.action, (), last.current_seq)
        reached: list[int] = []
        for _ in range(len(items) + 1):  # each item is looked at once per step at most
            if self._seq >= len(items):
                self.store.state = M.MISSION_STATE_COMPLETE
                self.store.current_seq = len(items) - 1
                return MissionStep(self._last_target, self._yaw, None, "done", tuple(reached), len(items) - 1)
            item = items[self._seq]
            self.store.current_seq = self._seq
            step, done = self._run(item, now_us, nav)
            if done and not self._held:
                reached.append(self._seq)
                self._held = not item.autocontinue
                if not self._held:
                    self._seq += 1
                    self._enter_item()
                    continue
            return MissionStep(step.target_pos_W, step.yaw, step.speed, step.action, tuple(reached),
                               self._seq)
        raise AssertionError("unreachable: the loop advances at most once per item")

    # --- per item -----------------------------------------------------------------------------
    def _sync_versions(self) -> None:
        self._plan_version = self.store.plan_version
        self._current_version = self.store.current_version

    def _enter_item(self) -> None:
        self._item_start: np.ndarray | None = None  # position when the item began (takeoff/land xy)
        self._reached_us: int | None = None  # when a waypoint was first reached (hold timer)
        self._rtl_phase = 0
        self._rtl_alt = 0.0
        self._held = False

    def _yaw_for(self, item: MissionItem, pos: np.ndarray, target: np.ndarray, radius: float) -> float:
        if math.isfinite(item.param4):
            self._yaw = -math.radians(item.param4)  # ψ_W = −yaw_NED (DESIGN §2)
        elif self.params["MIS_YAW_MODE"] == 1:
            d = target[:2] - pos[:2]
            if math.hypot(d[0], d[1]) > radius:
                self._yaw = math.atan2(d[1], d[0])  # heading toward the target in W (+y west)
        return self._yaw

    def _run(self, item: MissionItem, now_us: int, nav) -> tuple[MissionStep, bool]:
        pos = np.asarray(nav.pos_W, dtype=float)
        if self._item_start is None:
            self._item_start = pos.copy()
        cmd = item.command
        if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
            if item.param2 == _DEFAULT_SPEED:
                self._speed = None
            elif item.param2 > 0:
                self._speed = min(item.param2, self.params["MIS_SPEED_MAX"])
            return MissionStep(self._last_target, self._yaw, self._speed, "fly", (), item.seq), True
        if cmd == M.MAV_CMD_NAV_WAYPOINT:
            target = item_target_W(item, self.home)
            radius = item.param2 if item.param2 > 0 else self.params["NAV_ACC_RAD"]
            yaw = self._yaw_for(item, pos, target, radius)
            if self._reached_us is None and np.linalg.norm(pos - target) <= radius:
                self._reached_us = now_us
            done = self._reached_us is not None and now_us - self._reached_us >= item.param1 * US_PER_S
            return self._fly(target, yaw, "fly"), done
        if cmd == M.MAV_CMD_NAV_TAKEOFF:
            alt = float(item_target_W(item, self.home)[2])
            if alt <= 0 and item.frame != M.MAV_FRAME_GLOBAL and item.frame != M.MAV_FRAME_GLOBAL_INT:
                alt = self.params["MIS_TAKEOFF_ALT"]
            target = np.array([self._item_start[0], self._item_start[1], alt])
            yaw = self._yaw_for(item, pos, target, math.inf)
            done = abs(pos[2] - alt) <= self.params["NAV_ACC_RAD"]
            return self._fly(target, yaw, "takeoff", cruise=False), done
        if cmd == M.MAV_CMD_NAV_LAND:
            target = item_target_W(item, self.home)
            if item.frame != M.MAV_FRAME_LOCAL_NED and item.x == 0 and item.y == 0:
                target[:2] = self._item_start[:2]
            yaw = self._yaw_for(item, pos, target, math.inf)
            return self._fly(target, yaw, "land", cruise=False), self._landed(nav, target[2])
        if cmd == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self._rtl(pos, nav)
        raise ValueError(f"mission item {item.seq}: command {cmd} not executable (validate_item refuses it)")

    def _fly(self, target: np.ndarray, yaw: float, action: str, cruise: bool = True) -> MissionStep:
        """A step toward ``target``; ``cruise`` gives the mission speed, else the vehicle's default."""
        self._last_target = target
        return MissionStep(target, yaw, self._speed if cruise else None, action, (), self._seq)

    def _landed(self, nav, ground_z: float) -> bool:
        pos_z, vel_z = float(nav.pos_W[2]), float(nav.vel_W[2])
        p = self.params
        return pos_z - ground_z <= p["LNDMC_ALT_GND"] and abs(vel_z) <= p["LNDMC_Z_VEL_MAX"]

    def _rtl(self, pos: np.ndarray, nav) -> tuple[MissionStep, bool]:
        """Climb to RTL_RETURN_ALT if lower (phase 0), fly above home (1), land at home (2)."""
        acc = self.params["NAV_ACC_RAD"]
        if self._rtl_phase == 0:
            self._rtl_alt = max(float(self._item_start[2]), self.params["RTL_RETURN_ALT"])
            target = np.array([self._item_start[0], self._item_start[1], self._rtl_alt])
            if np.linalg.norm(pos - target) > acc:
                return self._fly(target, self._yaw, "fly"), False
            self._rtl_phase = 1
        if self._rtl_phase == 1:
            target = np.array([0.0, 0.0, self._rtl_alt])
            if np.linalg.norm(pos - target) > acc:
                return self._fly(target, self._yaw, "fly"), False
            self._rtl_phase = 2
        target = np.zeros(3)
        return self._fly(target, self._yaw, "land", cruise=False), self._landed(nav, 0.0)
