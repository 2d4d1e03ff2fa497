"""MAVLink mission microservice (design.md §6.2; https://mavlink.io/en/services/mission.html).

Operations, as the spec defines them (the vehicle is the server):

* Upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) ... MISSION_ITEM_INT(count-1) -> MISSION_ACK.
  One transfer per peer. Each item is checked (:func:`autopilot.navigation.mission.validate_item`) as it
  arrives; the first refusal ends the transfer with that MAV_MISSION_RESULT and the old plan is
  kept (the new plan is installed atomically, only after the last item). An out-of-sequence item
  is dropped and the expected one re-requested (the spec: "recoverable, not an error"); an item
  we already have (a GCS retransmission) is ignored. A request not answered within
  ``item_timeout_us`` is re-sent, up to ``retries`` times; then the upload is cancelled
  (MISSION_ACK MAV_MISSION_OPERATION_CANCELLED and a STATUSTEXT), keeping the old plan. A repeat
  of the final item after the upload completed gets the ACCEPTED ack again (our ack was lost).
  MISSION_COUNT = 0 clears the plan. A count above the store's limit gets MAV_MISSION_NO_SPACE.
  One upload per plan at a time: a second peer's MISSION_COUNT for a plan that another peer is
  uploading gets MAV_MISSION_DENIED (a new MISSION_COUNT from the same peer restarts its upload)
  while that upload progresses: an item accepted within :data:`UPLOAD_STALL_US`, and younger
  than :data:`UPLOAD_HOLD_US` plus :data:`UPLOAD_ITEM_US` per item (a restart by its own peer
  does not make it younger). Else the held upload is cancelled (MISSION_ACK
  MAV_MISSION_OPERATION_CANCELLED to its peer, a STATUSTEXT) and the new one starts, so one peer
  never locks another out for more than a few seconds.
  A MISSION_ACK from the GCS during its upload cancels it.
* Download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(i) -> MISSION_ITEM_INT(i)
  ... -> MISSION_ACK (from the GCS). Items come from a snapshot taken at MISSION_COUNT, so a
  plan replaced meanwhile cannot mix into the download; MISSION_COUNT is re-sent if no request
  follows within ``timeout_us``. A request out of range gets MAV_MISSION_INVALID_SEQUENCE.
* Legacy messages: MISSION_ITEM is accepted like MISSION_ITEM_INT (float x/y scaled); a
  MISSION_REQUEST is answered with MISSION_ITEM_INT, as the spec says.
* MISSION_CLEAR_ALL -> MISSION_ACK ACCEPTED (MAV_MISSION_TYPE_ALL clears every plan).
* MISSION_SET_CURRENT and MAV_CMD_DO_SET_MISSION_CURRENT (COMMAND_LONG/COMMAND_INT; param1 seq or
  -1, param2 reset): on success MISSION_CURRENT is broadcast at once; on failure a STATUSTEXT
  (and, for the command, COMMAND_ACK MAV_RESULT_FAILED, as common.xml specifies).
* MISSION_CURRENT (seq, total, mission_state, mission_mode) is streamed at 1 Hz of vehicle time and
  sent at once when the current item or the plan changes. ``total`` is UINT16_MAX with no
  mission. After the last item, seq stays at the last item (as PX4 does; MAVSDK expects it).
* MISSION_ITEM_REACHED: :meth:`MissionService.item_reached` (the shell passes MissionStep.reached).
* ``mission_mode`` (attribute, for MISSION_CURRENT): the shell sets 1 while the vehicle is in
  AUTO.MISSION and 2 otherwise (0, the default, means unknown); a started mission is reported
  MISSION_STATE_PAUSED while the vehicle is out of mission mode.

Mission types: MAV_MISSION_TYPE_MISSION is executed; FENCE and RALLY plans are stored and
returned (items must be fence / rally commands, else MAV_MISSION_UNSUPPORTED, with a frame,
position and params checked as a waypoint's: :func:`validate_item`), for the geofence failsafe to
read; any other type is answered MAV_MISSION_UNSUPPORTED.

All protocol replies go to the requesting peer (:meth:`Outbox.reply`) addressed to its system and
component; MISSION_CURRENT and MISSION_ITEM_REACHED are broadcast. Timeouts count in vehicle
time (:meth:`tick`); defaults are the spec's recommendations (1500 ms, 250 ms for items, 5
retries). A shell running faster than real time may pass longer values.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink
from autopilot.model.geo import Home
from autopilot.navigation.mission import (
    SUPPORTED_MISSION_TYPES,
    ItemError,
    MissionItem,
    MissionStore,
    validate_item,
)

__all__ = ["MissionService", "DEFAULT_TIMEOUT_US", "ITEM_TIMEOUT_US", "MAX_RETRIES",
           "MISSION_CURRENT_PERIOD_US"]

M = mavlink
DEFAULT_TIMEOUT_US = 1_500_000  # mavlink.io mission protocol, "Timeouts and Retries"
ITEM_TIMEOUT_US = 250_000  # ditto, waiting for mission items
MAX_RETRIES = 5  # ditto
#: A held upload blocks another peer's only while it progressed within this [µs] ...
UPLOAD_STALL_US = 2_000_000
#: ... and is younger than this plus UPLOAD_ITEM_US per item [µs].
UPLOAD_HOLD_US = 3_000_000
UPLOAD_ITEM_US = 50_000
MISSION_CURRENT_PERIOD_US = 1_000_000  # MISSION_CURRENT "should be streamed all the time (nominally at 1Hz)"
UINT16_MAX = 65535
STATUSTEXT_LEN = 50


@dataclass
class _Upload:
    mission_type: int
    count: int
    src: tuple[int, int]  # the GCS's (system, component), for target fields
    deadline_us: int
    items: list[MissionItem] = field(default_factory=list)
    retries: int = 0
    since_us: int = 0     # when this peer's hold on the plan began
    progress_us: int = 0  # the last item accepted (or the start)

    def blocks(self, now_us: int) -> bool:
        """Does this upload still hold its plan against another peer (module doc)?"""
        return (now_us - self.progress_us <= UPLOAD_STALL_US
                and now_us - self.since_us <= UPLOAD_HOLD_US + UPLOAD_ITEM_US * self.count)


@dataclass
class _Download:
    mission_type: int
    items: tuple[MissionItem, ...]
    src: tuple[int, int]
    deadline_us: int
    requested: bool = False
    retries: int = 0


class MissionService:
    """The mission protocol over a :class:`MissionStore` (see the module docstring).

    Parameters
    ----------
    store : the plans; uploads replace them, downloads read them.
    outbox : where messages go.
    sysid, compid : ours; messages addressed to others are ignored.
    home : the local origin (kept for the shell and for conversions; items stay in wire form).
    on_change : called with the mission type after a plan is replaced or cleared.
    timeout_us, item_timeout_us, retries : protocol timing, vehicle time.
    """

    def __init__(self, store: MissionStore, outbox: Outbox, sysid: int, compid: int, home: Home,
                 on_change: Callable[[int], None] | None = None, *, timeout_us: int = DEFAULT_TIMEOUT_US,
                 item_timeout_us: int = ITEM_TIMEOUT_US, retries: int = MAX_RETRIES):
        self.store = store
        self.outbox = outbox
        self.sysid = sysid
        self.compid = compid
        self.home = home
        self.on_change = on_change
        self.timeout_us = timeout_us
        self.item_timeout_us = item_timeout_us
        self.retries = retries
        self.mission_mode = 0  # MISSION_CURRENT.mission_mode: 0 unknown, 1 in mission mode, 2 suspended
        self._uploads: dict[Peer, _Upload] = {}
        self._downloads: dict[Peer, _Download] = {}
        self._completed: dict[Peer, tuple[int, int, tuple[int, int]]] = {}  # peer -> (type, count, src)
        self._last_current_us: int | None = None
        self._announced: tuple[int, int, int] | None = None  # (seq, total, state) last sent

    # --- Service interface ------------------------------------------------------------------
    def handle(self, msg: mavlink.MAVLink_message, peer: Peer, now_us: int) -> bool:
        kind = msg.get_type()
        handler = self._HANDLERS.get(kind)
        if handler is None:
            return False
        if kind in ("COMMAND_LONG", "COMMAND_INT") and msg.command != M.MAV_CMD_DO_SET_MISSION_CURRENT:
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return False
        handler(self, msg, peer, now_us)
        return True

    def tick(self, now_us: int) -> None:
        """Retransmissions and timeouts, and the MISSION_CURRENT stream."""
        for peer, up in list(self._uploads.items()):
            if now_us < up.deadline_us:
                continue
            if up.retries >= self.retries:
                del self._uploads[peer]
                self._ack(peer, up.src, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
                self._statustext(f"Mission upload timed out at item {len(up.items)}; old plan kept")
                continue
            up.retries += 1
            self._request(peer, up, now_us)
        for peer, down in list(self._downloads.items()):
            if now_us < down.deadline_us:
                continue
            if down.requested or down.retries >= self.retries:
                del self._downloads[peer]  # the GCS drives a download; forget it after silence
                continue
            down.retries += 1
            down.deadline_us = now_us + self.timeout_us
            count = M.MAVLink_mission_count_message(*down.src, len(down.items), down.mission_type)
            self.outbox.reply(peer, count)
        if (self._last_current_us is None or now_us - self._last_current_us >= MISSION_CURRENT_PERIOD_US
                or self._current_tuple() != self._announced):
            self.send_mission_current(now_us)

    # --- public helpers for the shell ---------------------------------------------------------
    def item_reached(self, seq: int) -> None:
        """Broadcast MISSION_ITEM_REACHED (the shell calls this for each MissionStep.reached)."""
        self.outbox.send(M.MAVLink_mission_item_reached_message(seq))

    def send_mission_current(self, now_us: int) -> None:
        """Broadcast MISSION_CURRENT now (and restart the 1 Hz period)."""
        seq, total, state = self._current_tuple()
        self.outbox.send(M.MAVLink_mission_current_message(seq, total, state, self.mission_mode))
        self._announced = (seq, total, state)
        self._last_current_us = now_us

    def set_current_command(self, seq: float, reset: float, now_us: int) -> int:
        """MAV_CMD_DO_SET_MISSION_CURRENT (for a command service): returns the MAV_RESULT."""
        if reset not in (0, 1):
            return M.MAV_RESULT_DENIED
        if not math.isfinite(seq) or seq != int(seq):
            self._statustext(f"Set current item {seq}: not a whole number")
            return M.MAV_RESULT_FAILED
        target = self.store.current_seq if seq == -1 else int(seq)
        if not 0 <= target < self.store.count():
            self._statustext(f"Set current item {seq:g} refused: mission has {self.store.count()} items")
            return M.MAV_RESULT_FAILED
        self.store.set_current(target)
        if reset == 1:
            self.store.reset()
        self.send_mission_current(now_us)
        return M.MAV_RESULT_ACCEPTED

    # --- upload -----------------------------------------------------------------------------
    def _on_count(self, msg, peer, now_us) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        mine = self._uploads.pop(peer, None)
        again = mine is not None and mine.mission_type == mtype  # a restart by the holder: no progress
        since_us, progress_us = (mine.since_us, mine.progress_us) if again else (now_us, now_us)
        self._completed.pop(peer, None)
        busy = False
        for p, up in list(self._uploads.items()):
            if p == peer or up.mission_type != mtype:
                continue
            if up.blocks(now_us):
                busy = True
            else:  # stalled or too long: it no longer locks others out
                del self._uploads[p]
                self._ack(p, up.src, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
                self._statustext("Mission upload stalled, cancelled for another ground station")
        if mtype not in SUPPORTED_MISSION_TYPES:
            self._ack(peer, src, M.MAV_MISSION_UNSUPPORTED, mtype)
        elif busy:
            self._ack(peer, src, M.MAV_MISSION_DENIED, mtype)
            self._statustext("Mission upload denied: another upload of this plan is in progress")
        elif msg.count > self.store.max_items:
            self._ack(peer, src, M.MAV_MISSION_NO_SPACE, mtype)
        elif msg.count == 0:
            self._install(peer, src, mtype, [])
        else:
            up = _Upload(mission_type=mtype, count=msg.count, src=src, deadline_us=now_us, since_us=since_us,
                         progress_us=progress_us)
            self._uploads[peer] = up
            self._request(peer, up, now_us)

    def _on_item(self, msg, peer, now_us) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self._uploads.get(peer)
        if up is None:
            done = self._completed.get(peer)
            if done is not None and msg.mission_type == done[0] and msg.seq == done[1] - 1:
                self._ack(peer, done[2], M.MAV_MISSION_ACCEPTED, done[0])  # our ack was lost
            else:
                self._ack(peer, src, M.MAV_MISSION_ERROR, msg.mission_type)  # no upload in progress
            return
        expected = len(up.items)
        if msg.seq < expected:
            return  # a retransmission of an item we have
        if msg.seq > expected:
            self._request(peer, up, now_us)  # out of sequence: drop it, re-request the expected one
            return
        try:
            item = MissionItem.from_msg(msg)
            result = validate_item(item, up.mission_type)
        except ItemError as exc:
            item, result = None, exc.result
        if result != M.MAV_MISSION_ACCEPTED:
            del self._uploads[peer]
            self._ack(peer, up.src, result, up.mission_type)
            self._statustext(f"Mission item {msg.seq} (cmd {msg.command}) refused, old plan kept")
            return
        up.items.append(item)
        up.retries = 0
        up.progress_us = now_us
        if len(up.items) == up.count:
            del self._uploads[peer]
            self._install(peer, up.src, up.mission_type, up.items)
        else:
            self._request(peer, up, now_us)

    def _request(self, peer, up: _Upload, now_us: int) -> None:
        request = M.MAVLink_mission_request_int_message(*up.src, len(up.items), up.mission_type)
        self.outbox.reply(peer, request)
        up.deadline_us = now_us + self.item_timeout_us

    def _install(self, peer, src, mission_type: int, items) -> None:
        self.store.replace(items, mission_type)
        self._completed[peer] = (mission_type, len(items), src)
        self._ack(peer, src, M.MAV_MISSION_ACCEPTED, mission_type)
        if self.on_change is not None:
            self.on_change(mission_type)

    # --- download ---------------------------------------------------------------------------
    def _on_request_list(self, msg, peer, now_us) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype not in SUPPORTED_MISSION_TYPES:
            self._ack(peer, src, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        items = self.store.items(mtype)
        if items:
            self._downloads[peer] = _Download(mtype, items, src, now_us + self.timeout_us)
        else:
            self._downloads.pop(peer, None)
        self.outbox.reply(peer, M.MAVLink_mission_count_message(*src, len(items), mtype))

    def _on_request(self, msg, peer, now_us) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype not in SUPPORTED_MISSION_TYPES:
            self._ack(peer, src, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        down = self._downloads.get(peer)
        if down is not None and down.mission_type == mtype:
            items = down.items
            down.requested = True
            down.deadline_us = now_us + self.retries * self.timeout_us
        else:
            items = self.store.items(mtype)
        if not 0 <= msg.seq < len(items):
            self._ack(peer, src, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        current = None
        if mtype == M.MAV_MISSION_TYPE_MISSION:
            current = int(msg.seq == self.store.current_seq)
        self.outbox.reply(peer, items[msg.seq].to_msg(*src, current=current))

    def _on_ack(self, msg, peer, now_us) -> None:
        down = self._downloads.get(peer)
        if down is not None and down.mission_type == msg.mission_type:
            del self._downloads[peer]  # download finished (or cancelled by the GCS)
        up = self._uploads.pop(peer, None)
        if up is not None:
            self._statustext("Mission upload cancelled by the ground station; old plan kept")

    # --- clear / current ----------------------------------------------------------------------
    def _on_clear(self, msg, peer, now_us) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype not in SUPPORTED_MISSION_TYPES and mtype != M.MAV_MISSION_TYPE_ALL:
            self._ack(peer, src, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        self.store.clear(mtype)
        self._ack(peer, src, M.MAV_MISSION_ACCEPTED, mtype)
        if self.on_change is not None:
            self.on_change(mtype)

    def _on_set_current(self, msg, peer, now_us) -> None:
        if self.store.set_current(msg.seq):
            self.send_mission_current(now_us)
        else:
            self._statustext(f"Set current item {msg.seq} refused: mission has {self.store.count()} items")

    def _on_command(self, msg, peer, now_us) -> None:
        result = self.set_current_command(msg.param1, msg.param2, now_us)
        self.outbox.reply(peer, M.MAVLink_command_ack_message(
            command=msg.command, result=result, progress=0, result_param2=0,
            target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent()))

    # --- plumbing ---------------------------------------------------------------------------
    def _current_tuple(self) -> tuple[int, int, int]:
        n = self.store.count()
        state = self.store.state
        if state == M.MISSION_STATE_ACTIVE and self.mission_mode == 2:
            state = M.MISSION_STATE_PAUSED  # started, but the vehicle left mission mode
        return (min(self.store.current_seq, max(n - 1, 0)), n if n else UINT16_MAX, state)

    def _ack(self, peer, src, result: int, mission_type: int) -> None:
        self.outbox.reply(peer, M.MAVLink_mission_ack_message(src[0], src[1], result, mission_type))

    def _statustext(self, text: str, severity: int = M.MAV_SEVERITY_ERROR) -> None:
        body = text[:STATUSTEXT_LEN].encode("ascii", "replace")
        self.outbox.send(M.MAVLink_statustext_message(severity, body))

    _HANDLERS = {
        "MISSION_COUNT": _on_count,
        "MISSION_ITEM_INT": _on_item,
        "MISSION_ITEM": _on_item,
        "MISSION_REQUEST_LIST": _on_request_list,
        "MISSION_REQUEST_INT": _on_request,
        "MISSION_REQUEST": _on_request,
        "MISSION_ACK": _on_ack,
        "MISSION_CLEAR_ALL": _on_clear,
        "MISSION_SET_CURRENT": _on_set_current,
        "COMMAND_LONG": _on_command,
        "COMMAND_INT": _on_command,
    }
