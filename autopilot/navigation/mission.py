"""Missions: the executor, with the plan types re-exported (design.md §6.2, mavlink.io mission protocol).

* :class:`MissionItem`, :class:`MissionStore`, :func:`validate_item` — from
  :mod:`autopilot.navigation.mission_items` (the wire-exact item, the on-board plans, the upload check).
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
NAV_LAND (21)              descend at x/y (lat = lon = 0 in a global frame: below the waypoint
                           just reached when the item follows a NAV_WAYPOINT -- where PX4, which
                           stops at a waypoint before a landing, touches down -- else where the
                           item starts) to the ground altitude z; reached when below z + LNDMC_ALT_GND with
                           |v_z| < LNDMC_Z_VEL_MAX (the vehicle's landed thresholds, without its
                           LNDMC_TRIG_TIME wait, so the item is reported before auto-disarm).
NAV_RETURN_TO_LAUNCH (20)  climb to RTL_RETURN_ALT if lower, fly above home, land there.
DO_CHANGE_SPEED (178)      param1 speed type 0 (air) or 1 (ground) -> horizontal cruise speed
                           param2 [m/s] (-1 no change, -2 back to the vehicle default
                           MPC_XY_CRUISE), clamped to MIS_SPEED_MAX; types 2/3 (climb/descent)
                           are refused (INVALID_PARAM1).
=========================  ===================================================================

Frames for NAV items: MAV_FRAME_GLOBAL(_INT), MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) and
MAV_FRAME_LOCAL_NED (see :mod:`autopilot.navigation.mission_items`); DO items take any frame.
``autocontinue = 0`` holds at the item once reached until the current item is changed. Positions
are in the paper W frame (x north, y west, z up, about home); yaw ψ_W = −yaw_NED (design.md §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from autopilot.model.geo import Home
from autopilot.navigation.mission_items import (
    DEFAULT_SPEED,
    DO_COMMANDS,
    FENCE_COMMANDS,
    GLOBAL_FRAMES,
    LAT_LON_SCALE,
    LOCAL_XY_SCALE,
    NAV_COMMANDS,
    NAV_FRAMES,
    RALLY_COMMANDS,
    RELATIVE_FRAMES,
    SUPPORTED_MISSION_TYPES,
    ItemError,
    MissionItem,
    MissionStore,
    item_target_W,
    validate_item,
)
from autopilot.params.store import ParamStore

__all__ = [
    "MissionStep", "MissionExecutor",
    # re-exported from autopilot.navigation.mission_items
    "MissionItem", "MissionStore", "ItemError", "validate_item", "item_target_W", "SUPPORTED_MISSION_TYPES",
    "NAV_COMMANDS", "DO_COMMANDS", "NAV_FRAMES", "GLOBAL_FRAMES", "RELATIVE_FRAMES", "FENCE_COMMANDS",
    "RALLY_COMMANDS", "LAT_LON_SCALE", "LOCAL_XY_SCALE",
]

M = mavlink
US_PER_S = 1_000_000


@dataclass(slots=True)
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
        self._waypoint_reached: np.ndarray | None = None  # the NAV_WAYPOINT just completed, if any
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
        self._waypoint_reached = None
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
        self._land_xy: np.ndarray | None = None  # where a position-less NAV_LAND descends

    def _yaw_for(self, item: MissionItem, pos: np.ndarray, target: np.ndarray, radius: float) -> float:
        if math.isfinite(item.param4):
            self._yaw = -math.radians(item.param4)  # ψ_W = −yaw_NED (design.md §2)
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
            if item.param2 == DEFAULT_SPEED:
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
            self._waypoint_reached = target.copy() if done else None
            return self._fly(target, yaw, "fly"), done
        if cmd != M.MAV_CMD_NAV_LAND:
            self._waypoint_reached = None  # only a landing right after a waypoint lands below it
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
                if self._land_xy is None:  # fixed when the item starts
                    wp = self._waypoint_reached
                    self._land_xy = (wp if wp is not None else self._item_start)[:2].copy()
                target[:2] = self._land_xy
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
