"""The MAVLink log protocol (mavlink.io/en/services/log.html), serving the flight logs (design.md §6.4).

* ``LOG_REQUEST_LIST(start, end)`` -> one ``LOG_ENTRY`` per log with an id in [start, end]
  (``end`` 0xFFFF: the last), oldest first, to the requester, paced (at most
  :data:`BURST_MESSAGES` per tick). Ids are 0-based, as PX4 numbers them (the spec lets a
  vehicle start at 0 or 1 and asks ground stations to handle both; QGroundControl and MAVProxy
  do): ``id`` 0 is the oldest log, ``num_logs`` the count, ``last_log_num`` the highest id,
  ``time_utc`` the UTC second the flight was armed, ``size`` in bytes. No logs: one LOG_ENTRY
  with id 0, num_logs 0, last_log_num 0, as the message definition requires. The log of a flight
  in progress is not listed until it is closed at disarming.
* ``LOG_REQUEST_DATA(id, ofs, count)`` -> ``LOG_DATA`` messages of 90 bytes from ``ofs`` until
  ``ofs + count`` or the end of the file (``count`` 0xFFFFFFFF: to the end), the last shorter.
  A request from ``ofs`` at or past the end gets one LOG_DATA with count 0 (PX4's answer); a
  transfer that ends exactly at the end of the file on a full 90-byte message adds that empty
  message, so a client that waits for a short message (MAVProxy) finishes without a timeout.
  Data go at most :data:`DATA_RATE_BPS` bytes per wall second (a token bucket refilled on the
  wall clock, :data:`BURST_MESSAGES` per tick at most), to the requester only: a download never
  floods the links or holds up the loop. A new request replaces the current one (one transfer
  at a time, as PX4); ids refer to the last listing (a fresh one is taken if none was).
  Unknown ids are ignored, as PX4 does.
* ``LOG_ERASE`` -> every closed log is deleted (a flight in progress keeps its log); a STATUSTEXT
  to the requester says how many.
* ``LOG_REQUEST_END`` -> the transfer stops. Logging never pauses for the protocol (the spec
  allows a vehicle to stop logging between LOG_REQUEST_LIST and LOG_REQUEST_END; here the
  protocol reads only closed files).

The protocol works armed or disarmed, as PX4's does: reads are paced and off the vehicle step.
Hostile input (design.md §6.3): every id, offset and count is an integer of its wire type,
checked against the listing and the file size before use; a request names nothing beyond them,
and the state is one listing and one transfer, whatever the number of requests; a listing is
rescanned only when a log was opened, closed or erased, or after :data:`LIST_CACHE_S`.
"""

from __future__ import annotations

import os
from pathlib import Path

from autopilot.flightlog.store import LogEntry
from autopilot.mavlink.heartbeat import statustext
from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink
from autopilot.mavlink.validate import integral

__all__ = ["LogService", "DATA_RATE_BPS", "BURST_MESSAGES", "LOG_DATA_LEN", "LIST_CACHE_S"]

#: Log data sent per wall second at most [bytes].
DATA_RATE_BPS = 200_000
#: Messages (LOG_ENTRY or LOG_DATA) per tick at most.
BURST_MESSAGES = 40
#: LOG_DATA.data length.
LOG_DATA_LEN = 90
#: A directory listing is reused for this long [s wall] unless a log was opened, closed or erased.
LIST_CACHE_S = 2.0
#: Bytes read from a log file at once.
_READ_BLOCK = 16 * 1024
_U16, _U32 = 0xFFFF, 0xFFFFFFFF
_IDS = frozenset({mavlink.MAVLINK_MSG_ID_LOG_REQUEST_LIST, mavlink.MAVLINK_MSG_ID_LOG_REQUEST_DATA,
                  mavlink.MAVLINK_MSG_ID_LOG_ERASE, mavlink.MAVLINK_MSG_ID_LOG_REQUEST_END})


class _Transfer:
    """The open log being served: the requester, the id, the file and the range still to send."""

    def __init__(self, peer: Peer, log_id: int, path: Path, f, size: int):
        self.peer, self.log_id, self.path, self.f, self.size = peer, log_id, path, f, size
        self.ofs = self.end = 0
        self.done = True
        self.last_count = -1
        self.block_ofs, self.block = 0, b""


class LogService:
    """The log protocol over the logs of ``logger`` (a :class:`~autopilot.flightlog.logger.FlightLogger`:
    its directory, and the file it is writing, which is never served). A wall-clock service:
    :meth:`tick` gets the wall time [µs]."""

    def __init__(self, logger, outbox: Outbox, sysid: int, compid: int, *,
                 rate_bps: float = DATA_RATE_BPS, burst: int = BURST_MESSAGES):
        self.logger, self.outbox, self.sysid, self.compid = logger, outbox, sysid, compid
        self.rate_bps, self.burst = float(rate_bps), int(burst)
        self._listing: list[LogEntry] | None = None
        self._listing_key = None
        self._listing_wall_us = 0
        self._to_list: tuple[Peer, int, int] | None = None  # (peer, next id, last id) still to send
        self._list_total = (0, 0)  # num_logs, last_log_num of the listing being sent
        self._xfer: _Transfer | None = None
        self._tokens = 0.0
        self._last_tick_us: int | None = None
        self._now_us = 0
        self._erased = 0

    # --- Service interface ----------------------------------------------------------------------
    def handle(self, msg, peer: Peer, now_us: int) -> bool:
        mid = msg.get_msgId()
        if mid not in _IDS:
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return False
        self._now_us = now_us
        if mid == mavlink.MAVLINK_MSG_ID_LOG_REQUEST_LIST:
            self._request_list(msg, peer)
        elif mid == mavlink.MAVLINK_MSG_ID_LOG_REQUEST_DATA:
            self._request_data(msg, peer)
        elif mid == mavlink.MAVLINK_MSG_ID_LOG_ERASE:
            self._erase(peer)
        else:
            self._end()
        return True

    def tick(self, now_us: int) -> None:
        """Send what is due: listing entries, then log data within the rate budget."""
        self._now_us = now_us
        last, self._last_tick_us = self._last_tick_us, now_us
        if last is not None and now_us > last:
            self._tokens = min(self._tokens + self.rate_bps * (now_us - last) * 1e-6,
                               float(self.burst * LOG_DATA_LEN))
        budget = self.burst
        while self._to_list is not None and budget > 0:
            peer, i, last = self._to_list
            self._send_entry(peer, i)
            self._to_list = (peer, i + 1, last) if i < last else None
            budget -= 1
        x = self._xfer
        while x is not None and not x.done and budget > 0 and self._tokens >= LOG_DATA_LEN:
            self._send_data(x)
            budget -= 1
            self._tokens -= LOG_DATA_LEN

    @property
    def transferring(self) -> bool:
        """True while LOG_DATA of a request remain to be sent."""
        return self._xfer is not None and not self._xfer.done

    # --- listing -----------------------------------------------------------------------------------
    def entries(self) -> list[LogEntry]:
        """The closed logs, oldest first (id = index), cached for LIST_CACHE_S."""
        lg = self.logger
        key = (lg.flights, lg.path, self._erased)
        fresh = self._now_us - self._listing_wall_us < LIST_CACHE_S * 1e6
        if self._listing is None or key != self._listing_key or not fresh:
            d = lg.dir
            self._listing = [] if d is None else d.entries(exclude=lg.path)[-_U16:]
            self._listing_key, self._listing_wall_us = key, self._now_us
        return self._listing

    def _request_list(self, msg, peer: Peer) -> None:
        entries = self.entries()  # cached: a flood of requests does not rescan the directory
        n = len(entries)
        if n == 0:
            self.outbox.reply(peer, mavlink.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            self._to_list = None
            return
        start, end = int(msg.start), int(msg.end)  # uint16 on the wire
        first, last = min(start, n - 1), min(end, n - 1)
        self._list_total = (n, n - 1)
        self._to_list = (peer, first, last) if first <= last else None

    def _send_entry(self, peer: Peer, i: int) -> None:
        entries = self._listing or []
        if i >= len(entries):
            return
        e = entries[i]
        num, last = self._list_total
        self.outbox.reply(peer, mavlink.MAVLink_log_entry_message(
            id=i, num_logs=num, last_log_num=last, time_utc=min(max(e.time_utc, 0), _U32),
            size=min(e.size, _U32)))

    # --- data --------------------------------------------------------------------------------------
    def _request_data(self, msg, peer: Peer) -> None:
        log_id = integral(msg.id, 0, _U16)
        ofs = integral(msg.ofs, 0, _U32)
        count = integral(msg.count, 0, _U32)
        if log_id is None or ofs is None or count is None:
            return
        entries = self._listing if self._listing is not None else self.entries()
        if log_id >= len(entries):
            return  # unknown id: ignored (PX4)
        path = entries[log_id].path
        x = self._xfer
        if x is None or x.path != path:
            self._end()
            f, size = self._open(path)
            if f is None:
                return
            x = self._xfer = _Transfer(peer, log_id, path, f, size)
        x.peer, x.log_id = peer, log_id
        x.ofs, x.end, x.done, x.last_count = ofs, min(x.size, ofs + count), False, -1
        if ofs >= x.size:
            self._send_empty(x)

    @staticmethod
    def _open(path: Path):
        """(the file opened for reading, its size), or (None, 0)."""
        try:
            f = open(path, "rb")  # noqa: SIM115 - kept open for the transfer, closed by _end
        except OSError:
            return None, 0
        try:
            size = os.fstat(f.fileno()).st_size
        except OSError:
            f.close()
            return None, 0
        return f, size

    def _read(self, x: _Transfer, n: int) -> bytes:
        rel = x.ofs - x.block_ofs
        if rel < 0 or rel + n > len(x.block):
            try:
                x.f.seek(x.ofs)
                x.block = x.f.read(_READ_BLOCK)
            except (OSError, ValueError):
                x.block = b""
            x.block_ofs, rel = x.ofs, 0
        return x.block[rel:rel + n]

    def _send_data(self, x: _Transfer) -> None:
        n = x.end - x.ofs
        if n <= 0:  # the request ended exactly at the end of the file on a full message
            self._send_empty(x)
            return
        data = self._read(x, min(LOG_DATA_LEN, n))
        if not data:  # the file shrank: no more data
            self._send_empty(x)
            return
        k = len(data)
        self.outbox.reply(x.peer, mavlink.MAVLink_log_data_message(
            id=x.log_id, ofs=x.ofs, count=k, data=list(data.ljust(LOG_DATA_LEN, b"\x00"))))
        x.ofs += k
        x.last_count = k
        # done: a short message, or the requested range sent short of the end of the file (a
        # full message ending at the end of the file is followed by an empty one)
        if k < LOG_DATA_LEN or (x.ofs >= x.end and x.end < x.size):
            x.done = True

    def _send_empty(self, x: _Transfer) -> None:
        self.outbox.reply(x.peer, mavlink.MAVLink_log_data_message(
            id=x.log_id, ofs=min(x.ofs, _U32), count=0, data=[0] * LOG_DATA_LEN))
        x.last_count = 0
        x.done = True

    def _end(self) -> None:
        x, self._xfer = self._xfer, None
        if x is not None:
            try:
                x.f.close()
            except OSError:
                pass

    # --- erase -------------------------------------------------------------------------------------
    def _erase(self, peer: Peer) -> None:
        self._end()
        self._to_list = None
        d = self.logger.dir
        n = 0 if d is None else d.erase_all(exclude=self.logger.path)
        self._erased += 1
        self._listing = None
        for m in statustext(f"Logs erased: {n}", mavlink.MAV_SEVERITY_INFO):
            self.outbox.reply(peer, m)
