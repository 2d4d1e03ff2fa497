"""Mission files: a small YAML format and QGroundControl ``.plan`` files -> MissionItem lists.

Both loaders return a :class:`MissionPlan`: the mission items (numbered 0..n-1, ready for the
mission protocol as MISSION_ITEM_INT), optional fence and rally items and an optional home.

YAML format (``save_yaml`` writes it, ``load_yaml`` reads it)::

    # Navig8 mission
    home: {lat: 47.397742, lon: 8.545594, alt: 488.0}   # optional; informative (planned home)
    frame: relative            # default for lat/lon items: relative (altitude above home,
                               # MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) or amsl (MAV_FRAME_GLOBAL_INT)
    items:
      - {cmd: takeoff, alt: 3}                           # alt 0 or absent: MIS_TAKEOFF_ALT
      - {cmd: waypoint, lat: 47.3978, lon: 8.5456, alt: 5, hold: 2, radius: 0.5, yaw: 90}
      - {cmd: waypoint, frame: local, north: 10, east: 5, alt: 3}   # MAV_FRAME_LOCAL_NED about home
      - {cmd: speed, speed: 3}                           # DO_CHANGE_SPEED, ground speed [m/s]
      - {cmd: land}                                      # here (or give lat/lon)
      - {cmd: rtl}                                       # NAV_RETURN_TO_LAUNCH
      - {command: 16, frame: 6, params: [0, 0, 0, null, 47.39, 8.54, 5]}   # any raw item

Item keys: ``hold`` [s] (param1), ``radius`` [m] (param2, 0 = MIS_ACC_RAD), ``yaw`` [deg, NED,
clockwise from north] (param4; absent = NaN, the vehicle's heading mode), ``alt`` [m, up],
``autocontinue`` (default true). A raw item gives ``command``, ``frame`` and the seven
``params`` exactly as a QGC SimpleItem does (null = NaN; params 5/6 in degrees for global frames,
metres for local frames).

``.plan`` (QGroundControl JSON): ``mission.items`` of ``type: SimpleItem`` (``command``,
``frame``, ``params[7]``, ``autoContinue``), ``mission.plannedHomePosition`` [lat, lon, alt AMSL],
``geoFence.polygons``/``circles`` and ``rallyPoints.points``. ComplexItems (surveys, corridor
scans, structure scans) are refused with a clear error: flatten them in QGC first. The non-INT
global frames of the file (0, 3) become their MISSION_ITEM_INT variants (5, 6).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import yaml
from pymavlink.dialects.v20 import common as M

from autopilot.model.geo import Home
from autopilot.navigation.mission_items import (
    GLOBAL_FRAMES,
    LAT_LON_SCALE,
    LOCAL_XY_SCALE,
    RELATIVE_FRAMES,
    MissionItem,
)

__all__ = ["MissionPlan", "MissionFileError", "load_mission", "load_yaml", "load_plan", "save_yaml"]

_TO_INT_FRAME = {M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL_INT,
                 M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_FRAME_NAMES = {"relative": M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, "amsl": M.MAV_FRAME_GLOBAL_INT,
                "local": M.MAV_FRAME_LOCAL_NED}
_CMD_NAMES = {"waypoint": M.MAV_CMD_NAV_WAYPOINT, "takeoff": M.MAV_CMD_NAV_TAKEOFF,
              "land": M.MAV_CMD_NAV_LAND, "rtl": M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
              "speed": M.MAV_CMD_DO_CHANGE_SPEED}
_ITEM_KEYS = {"cmd", "frame", "lat", "lon", "north", "east", "alt", "hold", "radius", "yaw", "speed",
              "autocontinue"}
_RAW_KEYS = {"command", "frame", "params", "autocontinue"}


class MissionFileError(ValueError):
    """A mission file could not be read; the message says where and why."""


@dataclass(frozen=True)
class MissionPlan:
    """What a mission file holds: the mission, fence and rally items, and the planned home."""

    mission: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    home: Home | None = None


def load_mission(path) -> MissionPlan:
    """Load a ``.plan`` (JSON) or ``.yaml``/``.yml`` mission file."""
    path = Path(path)
    if path.suffix.lower() == ".plan":
        return load_plan(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        return load_yaml(path)
    raise MissionFileError(f"{path}: unknown mission file type (use .plan or .yaml)")


# --- positions: file units <-> MISSION_ITEM_INT fields ------------------------------------------
def _encode_xy(frame: int, p5, p6) -> tuple[int, int]:
    p5 = 0.0 if p5 is None else float(p5)
    p6 = 0.0 if p6 is None else float(p6)
    if frame in GLOBAL_FRAMES | RELATIVE_FRAMES:
        return round(p5 * LAT_LON_SCALE), round(p6 * LAT_LON_SCALE)
    if frame == M.MAV_FRAME_LOCAL_NED:
        return round(p5 * LOCAL_XY_SCALE), round(p6 * LOCAL_XY_SCALE)
    return round(p5), round(p6)


def _decode_xy(item: MissionItem) -> tuple[float, float]:
    if item.frame in GLOBAL_FRAMES | RELATIVE_FRAMES:
        return item.x / LAT_LON_SCALE, item.y / LAT_LON_SCALE
    if item.frame == M.MAV_FRAME_LOCAL_NED:
        return item.x / LOCAL_XY_SCALE, item.y / LOCAL_XY_SCALE
    return float(item.x), float(item.y)


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _raw_item(seq: int, command: int, frame: int, params, autocontinue=True,
              mission_type: int = M.MAV_MISSION_TYPE_MISSION, where: str = "") -> MissionItem:
    if not isinstance(params, (list, tuple)) or len(params) != 7:
        raise MissionFileError(f"{where}: 'params' must be a list of 7 numbers (null = NaN)")
    try:
        frame = _TO_INT_FRAME.get(int(frame), int(frame))
        p = [_num(v) for v in params]
    except (TypeError, ValueError) as exc:
        raise MissionFileError(f"{where}: {exc}") from exc
    x, y = _encode_xy(frame, params[4], params[5])
    return MissionItem(seq=seq, frame=frame, command=int(command), autocontinue=int(bool(autocontinue)),
                       param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=x, y=y,
                       z=0.0 if params[6] is None else p[6], mission_type=mission_type)


# --- QGroundControl .plan ------------------------------------------------------------------------
def load_plan(path) -> MissionPlan:
    """Read a QGroundControl ``.plan`` file (see the module docstring)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise MissionFileError(f"{path}: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan" or "mission" not in doc:
        raise MissionFileError(f"{path}: not a QGroundControl plan (fileType 'Plan' with a 'mission')")
    mission = doc["mission"]
    items: list[MissionItem] = []
    for i, entry in enumerate(mission.get("items", [])):
        where = f"{path}: mission item {i}"
        if entry.get("type") != "SimpleItem":
            kind = entry.get("complexItemType", entry.get("type"))
            raise MissionFileError(f"{where}: {kind!r} items are not supported (only SimpleItem); "
                                   "convert it to waypoints in QGroundControl")
        items.append(_raw_item(len(items), entry["command"], entry["frame"], entry.get("params"),
                               entry.get("autoContinue", True), where=where))
    home = None
    planned = mission.get("plannedHomePosition")
    if planned:
        home = Home(float(planned[0]), float(planned[1]), float(planned[2]))
    fence = _plan_fence(doc.get("geoFence") or {})
    rally = tuple(MissionItem(i, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_RALLY_POINT,
                              x=round(p[0] * LAT_LON_SCALE), y=round(p[1] * LAT_LON_SCALE), z=p[2],
                              mission_type=M.MAV_MISSION_TYPE_RALLY)
                  for i, p in enumerate((doc.get("rallyPoints") or {}).get("points", [])))
    return MissionPlan(tuple(items), fence, rally, home)


def _plan_fence(fence_doc: dict) -> tuple[MissionItem, ...]:
    out: list[MissionItem] = []
    ft = M.MAV_MISSION_TYPE_FENCE
    for poly in fence_doc.get("polygons", []):
        cmd = (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION if poly.get("inclusion", True)
               else M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        vertices = poly["polygon"]
        for lat, lon in vertices:
            x, y = round(lat * LAT_LON_SCALE), round(lon * LAT_LON_SCALE)
            out.append(MissionItem(len(out), M.MAV_FRAME_GLOBAL_INT, cmd, param1=len(vertices), x=x, y=y,
                                   mission_type=ft))
    for circ in fence_doc.get("circles", []):
        cmd = (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION if circ.get("inclusion", True)
               else M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION)
        (lat, lon), radius = circ["circle"]["center"], circ["circle"]["radius"]
        out.append(MissionItem(len(out), M.MAV_FRAME_GLOBAL_INT, cmd, param1=radius,
                               x=round(lat * LAT_LON_SCALE), y=round(lon * LAT_LON_SCALE), mission_type=ft))
    return tuple(out)


# --- YAML ----------------------------------------------------------------------------------------
def load_yaml(path) -> MissionPlan:
    """Read the YAML mission format (see the module docstring)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise MissionFileError(f"{path}: {exc}") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("items"), list):
        raise MissionFileError(f"{path}: needs an 'items:' list")
    default = doc.get("frame", "relative")
    if default not in ("relative", "amsl"):
        raise MissionFileError(f"{path}: 'frame' must be relative or amsl, got {default!r}")
    home = None
    if doc.get("home") is not None:
        h = doc["home"]
        try:
            home = Home(float(h["lat"]), float(h["lon"]), float(h["alt"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise MissionFileError(f"{path}: home needs lat, lon, alt ({exc})") from exc
    items = tuple(_yaml_item(seq, entry, default, f"{path}: item {seq}")
                  for seq, entry in enumerate(doc["items"]))
    return MissionPlan(items, home=home)


def _yaml_item(seq: int, e, default_frame: str, where: str) -> MissionItem:
    if not isinstance(e, dict):
        raise MissionFileError(f"{where}: must be a mapping")
    if "command" in e:
        extra = set(e) - _RAW_KEYS
        if extra:
            raise MissionFileError(f"{where}: unknown keys {sorted(extra)} for a raw item")
        if "frame" not in e:
            raise MissionFileError(f"{where}: a raw item needs 'frame'")
        return _raw_item(seq, e["command"], e["frame"], e.get("params"), e.get("autocontinue", True),
                         where=where)
    extra = set(e) - _ITEM_KEYS
    if extra:
        raise MissionFileError(f"{where}: unknown keys {sorted(extra)}")
    name = e.get("cmd")
    if name not in _CMD_NAMES:
        raise MissionFileError(f"{where}: 'cmd' must be one of {sorted(_CMD_NAMES)}, got {name!r}")
    cmd = _CMD_NAMES[name]
    cont = e.get("autocontinue", True)
    if cmd == M.MAV_CMD_DO_CHANGE_SPEED:
        if "speed" not in e:
            raise MissionFileError(f"{where}: speed item needs 'speed' [m/s]")
        return MissionItem(seq, M.MAV_FRAME_MISSION, cmd, autocontinue=int(bool(cont)),
                           param1=M.SPEED_TYPE_GROUNDSPEED, param2=float(e["speed"]), param3=-1.0)
    frame_name = e.get("frame", "local" if ("north" in e or "east" in e) else default_frame)
    if frame_name not in _FRAME_NAMES:
        raise MissionFileError(f"{where}: frame must be one of {sorted(_FRAME_NAMES)}, got {frame_name!r}")
    frame = _FRAME_NAMES[frame_name]
    alt = float(e.get("alt", 0.0))
    if frame == M.MAV_FRAME_LOCAL_NED:
        p5, p6, z = e.get("north", 0.0), e.get("east", 0.0), -alt
    else:
        p5, p6, z = e.get("lat", 0.0), e.get("lon", 0.0), alt
        if cmd == M.MAV_CMD_NAV_WAYPOINT and ("lat" not in e or "lon" not in e):
            raise MissionFileError(f"{where}: a waypoint needs lat and lon (or north/east)")
    p1 = float(e.get("hold", 0.0)) if cmd == M.MAV_CMD_NAV_WAYPOINT else 0.0
    p2 = float(e.get("radius", 0.0)) if cmd == M.MAV_CMD_NAV_WAYPOINT else 0.0
    yaw = float(e["yaw"]) if e.get("yaw") is not None else math.nan
    x, y = _encode_xy(frame, p5, p6)
    return MissionItem(seq, frame, cmd, autocontinue=int(bool(cont)), param1=p1, param2=p2, param4=yaw,
                       x=x, y=y, z=z)


def save_yaml(path, items, home: Home | None = None) -> None:
    """Write mission items in the YAML format; :func:`load_yaml` reads back the same items."""
    entries = [_yaml_entry(it) for it in items]
    doc: dict = {}
    if home is not None:
        doc["home"] = {"lat": home.lat_deg, "lon": home.lon_deg, "alt": home.alt_m}
    doc["items"] = entries
    text = "# Navig8 mission (gcs_scripts/client/mission_files.py describes the format)\n"
    body = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)
    Path(path).write_text(text + body, encoding="utf-8")


def _yaml_entry(it: MissionItem) -> dict:
    names = {v: k for k, v in _CMD_NAMES.items()}
    frames = {v: k for k, v in _FRAME_NAMES.items()}
    e: dict
    nav_simple = (it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
                                 M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
                  and it.frame in frames and it.param3 == 0
                  and (it.command == M.MAV_CMD_NAV_WAYPOINT or (it.param1 == 0 and it.param2 == 0)))
    speed_simple = (it.command == M.MAV_CMD_DO_CHANGE_SPEED and it.frame == M.MAV_FRAME_MISSION
                    and it.param1 == M.SPEED_TYPE_GROUNDSPEED and it.param3 == -1 and it.param4 == 0
                    and it.x == 0 and it.y == 0 and it.z == 0)
    if speed_simple:
        e = {"cmd": "speed", "speed": it.param2}
    elif nav_simple:
        e = {"cmd": names[it.command], "frame": frames[it.frame]}
        p5, p6 = _decode_xy(it)
        if it.frame == M.MAV_FRAME_LOCAL_NED:
            e.update(north=p5, east=p6, alt=-it.z if it.z != 0 else 0.0)
        else:
            e.update(lat=p5, lon=p6, alt=it.z)
        if it.command == M.MAV_CMD_NAV_WAYPOINT:
            e.update(hold=it.param1, radius=it.param2)
        if not math.isnan(it.param4):
            e["yaw"] = it.param4
    else:
        p5, p6 = _decode_xy(it)
        params = [it.param1, it.param2, it.param3, it.param4, p5, p6, it.z]
        e = {"command": it.command, "frame": it.frame,
             "params": [None if math.isnan(v) else v for v in params]}
    if not it.autocontinue:
        e["autocontinue"] = False
    return e
