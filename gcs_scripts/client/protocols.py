"""The parameter and mission microservices, client side (mavlink.io; design.md §6.2).

Mission items are :class:`autopilot.navigation.mission_items.MissionItem` (the vehicle's own type: one
MISSION_ITEM_INT, field for field); :func:`same_item` compares an upload with its download.

Mixed into :class:`gcs_scripts.client.vehicle.Vehicle`; every exchange is a request re-sent while
unanswered plus one :meth:`Vehicle.wait` (vehicle-time timeout, typed error, no sleeps).

* Parameters: PARAM_REQUEST_READ / PARAM_SET / PARAM_REQUEST_LIST -> PARAM_VALUE, all REAL32.
  A set is confirmed by the echoed PARAM_VALUE; a different echo means the vehicle refused.
* Missions (mission_type 0): upload (MISSION_COUNT, answer MISSION_REQUEST(_INT) with
  MISSION_ITEM_INT, end on MISSION_ACK), download (MISSION_REQUEST_LIST, MISSION_COUNT,
  MISSION_REQUEST_INT per item, final MISSION_ACK), clear (MISSION_CLEAR_ALL).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from pymavlink.dialects.v20 import common as mavlink

from autopilot.navigation.mission_items import MissionItem
from gcs_scripts.client.waits import RetryTimer

__all__ = ["same_item", "ParamRejected", "MissionError", "ParamMissionMixin"]

_RESEND_S = 0.5
_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


class ParamRejected(ValueError):
    """The vehicle answered a PARAM_SET with a value other than the one requested."""

    def __init__(self, name: str, requested: float, stored: float):
        self.name, self.requested, self.stored = name, requested, stored
        super().__init__(f"parameter {name}: requested {requested:g}, vehicle kept {stored:g}")


class MissionError(RuntimeError):
    """A mission transaction ended with a MISSION_ACK other than ACCEPTED."""


def same_item(a: MissionItem, b: MissionItem, tol: float = 1e-4) -> bool:
    """Two mission items equal up to float32 rounding (NaN equals NaN), ``current`` and
    ``mission_type`` aside: what a download must give back of an upload."""

    def eq(x: float, y: float) -> bool:
        return (math.isnan(x) and math.isnan(y)) or abs(x - y) <= tol * max(1.0, abs(x))

    ints = (a.seq, a.frame, a.command, a.autocontinue, a.x, a.y)
    floats = ("param1", "param2", "param3", "param4", "z")
    return ints == (b.seq, b.frame, b.command, b.autocontinue, b.x, b.y) and all(
        eq(getattr(a, f), getattr(b, f)) for f in floats
    )


def _name(param_id) -> str:
    return param_id.decode() if isinstance(param_id, bytes) else str(param_id).rstrip("\x00")


class ParamMissionMixin:
    """Parameter and mission protocols over ``self.conn`` / ``self.pump`` / ``self.wait``."""

    # --- parameters ---------------------------------------------------------------------------

    def get_param(self, name: str, timeout_s: float = 5.0) -> float:
        """Read one parameter by name (PARAM_REQUEST_READ, index -1)."""
        retry = RetryTimer(self.clock.now, _RESEND_S)

        def getter():
            if retry.due():
                self.conn.mav.param_request_read_send(
                    self.target_system, self.target_component, name.encode(), -1
                )
                retry.sent()
            m = self.pump()
            return (
                m if m is not None and m.get_type() == "PARAM_VALUE" and _name(m.param_id) == name else None
            )

        return float(
            self.wait(
                getter, lambda _m: True, timeout_s=timeout_s, description=f"PARAM_VALUE {name}"
            ).param_value
        )

    def set_param(self, name: str, value: float, timeout_s: float = 5.0, check: bool = True) -> float:
        """Set one parameter (REAL32) and return the value the vehicle echoed.

        Raises :class:`ParamRejected` when ``check`` and the echo differs (float32 rounding aside).
        """
        retry = RetryTimer(self.clock.now, _RESEND_S)

        def getter():
            if retry.due():
                self.conn.mav.param_set_send(
                    self.target_system, self.target_component, name.encode(), float(value), _REAL32
                )
                retry.sent()
            m = self.pump()
            return (
                m if m is not None and m.get_type() == "PARAM_VALUE" and _name(m.param_id) == name else None
            )

        stored = float(
            self.wait(
                getter, lambda _m: True, timeout_s=timeout_s, description=f"PARAM_VALUE echo of {name}"
            ).param_value
        )
        if check and abs(stored - value) > 1e-6 * max(1.0, abs(value)):
            raise ParamRejected(name, value, stored)
        return stored

    def fetch_all_params(self, timeout_s: float = 30.0) -> dict[str, float]:
        """PARAM_REQUEST_LIST, then re-request any missing index by PARAM_REQUEST_READ."""
        values: dict[int, tuple[str, float]] = {}
        state = {"count": None, "last_rx": time.monotonic(), "listed": False}

        def getter():
            now = time.monotonic()
            if not state["listed"] or (state["count"] is None and now - state["last_rx"] > _RESEND_S * 2):
                self.conn.mav.param_request_list_send(self.target_system, self.target_component)
                state["listed"], state["last_rx"] = True, now
            elif state["count"] is not None and now - state["last_rx"] > _RESEND_S:
                for idx in [i for i in range(state["count"]) if i not in values][:20]:
                    self.conn.mav.param_request_read_send(self.target_system, self.target_component, b"", idx)
                state["last_rx"] = now
            m = self.pump()
            if m is not None and m.get_type() == "PARAM_VALUE":
                state["count"], state["last_rx"] = m.param_count, time.monotonic()
                if 0 <= m.param_index < m.param_count:
                    values[m.param_index] = (_name(m.param_id), float(m.param_value))
            return len(values) if state["count"] is not None else None

        self.wait(getter, lambda n: n >= state["count"], timeout_s=timeout_s, description="all parameters")
        return {name: val for _, (name, val) in sorted(values.items())}

    # --- missions -----------------------------------------------------------------------------

    def _ack_or_raise(self, m, what: str) -> None:
        if m.type != mavlink.MAV_MISSION_ACCEPTED:
            raise MissionError(f"{what}: {mavlink.enums['MAV_MISSION_RESULT'][m.type].name}")

    def upload_mission(self, items: Sequence[MissionItem], timeout_s: float = 20.0) -> None:
        """Upload ``items`` (their seq must be 0..n-1) and wait for the final MISSION_ACK."""
        if [it.seq for it in items] != list(range(len(items))):
            raise ValueError("mission items must be numbered 0..n-1")
        state = {"sent": -math.inf, "requested": False}

        def getter():
            if not state["requested"] and time.monotonic() - state["sent"] > _RESEND_S * 2:
                self.conn.mav.mission_count_send(self.target_system, self.target_component, len(items), 0)
                state["sent"] = time.monotonic()
            m = self.pump()
            if m is None:
                return None
            if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and m.mission_type == 0:
                state["requested"] = True
                if 0 <= m.seq < len(items):
                    it = items[m.seq]
                    self.conn.mav.mission_item_int_send(
                        self.target_system,
                        self.target_component,
                        it.seq,
                        it.frame,
                        it.command,
                        it.current,
                        it.autocontinue,
                        it.param1,
                        it.param2,
                        it.param3,
                        it.param4,
                        it.x,
                        it.y,
                        it.z,
                        0,
                    )
                return None
            return m if m.get_type() == "MISSION_ACK" and m.mission_type == 0 else None

        self._ack_or_raise(
            self.wait(getter, lambda _m: True, timeout_s=timeout_s, description="mission upload ACK"),
            "mission upload",
        )

    def download_mission(self, timeout_s: float = 20.0) -> list[MissionItem]:
        """Download the vehicle's mission (mission_type 0)."""
        got: dict[int, MissionItem] = {}
        state = {"count": None, "sent": -math.inf}

        def getter():
            if time.monotonic() - state["sent"] > _RESEND_S:
                if state["count"] is None:
                    self.conn.mav.mission_request_list_send(self.target_system, self.target_component, 0)
                else:
                    self.conn.mav.mission_request_int_send(
                        self.target_system, self.target_component, len(got), 0
                    )
                state["sent"] = time.monotonic()
            m = self.pump()
            if (
                m is not None
                and m.get_type() == "MISSION_COUNT"
                and m.mission_type == 0
                and state["count"] is None
            ):
                state["count"], state["sent"] = m.count, -math.inf
            elif m is not None and m.get_type() == "MISSION_ITEM_INT" and m.seq == len(got):
                got[m.seq] = MissionItem.from_msg(m)
                state["sent"] = -math.inf
            return None if state["count"] is None else len(got)

        self.wait(getter, lambda n: n >= state["count"], timeout_s=timeout_s, description="mission download")
        self.conn.mav.mission_ack_send(
            self.target_system, self.target_component, mavlink.MAV_MISSION_ACCEPTED, 0
        )
        return [got[i] for i in range(state["count"])]

    def clear_mission(self, timeout_s: float = 10.0) -> None:
        """MISSION_CLEAR_ALL and wait for its MISSION_ACK."""
        sent = [-math.inf]

        def getter():
            if time.monotonic() - sent[0] > _RESEND_S * 2:
                self.conn.mav.mission_clear_all_send(self.target_system, self.target_component, 0)
                sent[0] = time.monotonic()
            m = self.pump()
            return m if m is not None and m.get_type() == "MISSION_ACK" and m.mission_type == 0 else None

        self._ack_or_raise(
            self.wait(getter, lambda _m: True, timeout_s=timeout_s, description="mission clear ACK"),
            "mission clear",
        )

    def set_current_mission_item(self, seq: int, timeout_s: float = 5.0) -> None:
        """MAV_CMD_DO_SET_MISSION_CURRENT (the command form of the mission protocol)."""
        self.command_long(mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, [seq], timeout_s=timeout_s)
