"""MAVLink parameter microservice (design.md §6.2; https://mavlink.io/en/services/parameter.html).

Serves the :class:`autopilot.params.ParamStore` to ground stations:

* ``PARAM_REQUEST_LIST`` -> every parameter as ``PARAM_VALUE`` (``param_count`` = N,
  ``param_index`` = 0..N-1, the store's stable sorted order), **paced**: ``rate_per_tick``
  messages per :meth:`ParamService.tick`, never all at once (the spec asks the drone to leave
  bandwidth for other traffic). A new request restarts the stream at index 0, so every
  requester ends up with the full set (the output is broadcast).
* ``PARAM_REQUEST_READ`` by name (``param_index`` = -1) or by index (``param_index`` >= 0;
  the name is then ignored, as the message definition says) -> one ``PARAM_VALUE``.
* ``PARAM_SET`` -> ``store.set``; the answer is always a ``PARAM_VALUE`` carrying exactly
  the value now stored (float32), whether the write succeeded or not. With the store's
  coalesced writer (:mod:`autopilot.params.writer`) the echo of a change goes out once the
  values file holds it (a later tick), so an echoed value survives a ``kill -9``. A refused value
  (non-finite, out of range, not a whole number for an integer parameter, or an
  unsupported ``param_type``) also gets a ``STATUSTEXT`` (severity ERROR) saying why. A change
  of a parameter that applies only after a restart (``reboot_required`` in its schema) gets a
  ``STATUSTEXT`` (severity WARNING) saying so.

Unknown names (decision, per the spec): there is no value to put in a ``PARAM_VALUE``, so none
is sent (the spec's older behaviour, also PX4's: ignore the request), but a ``STATUSTEXT``
(severity ERROR) says why, as the spec recommends. Per the spec's newer text ("if PARAM_ERROR
is supported, it should be sent for any error, alongside PARAM_VALUE if its value can be
known") every refusal also gets a ``PARAM_ERROR`` to the requester (DOES_NOT_EXIST or
VALUE_OUT_OF_RANGE), sent before the PARAM_VALUE echo. PARAM_ERROR is still marked
work-in-progress in common.xml, but MAVSDK 4 uses it: with it a refused ``set_param_float``
fails at once with VALUE_OUT_OF_RANGE instead of retrying five times and timing out (measured
with MAVSDK 4.1.0). ``param_error=False`` turns it off; other clients ignore the message.

Encoding: every parameter is ``MAV_PARAM_TYPE_REAL32``; for a float the bytewise and
C-cast encodings are the same bits, so ``PARAM_VALUE.param_value`` is simply the stored
float32. A ``PARAM_SET`` that declares an integer ``param_type`` (8/16/32-bit) is decoded
bytewise (the capability the autopilot advertises, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_
BYTEWISE), i.e. the float's four bytes are re-read as that integer type; 64-bit types cannot
travel in a float field and are refused.

PX4's off-spec parameter-hash PARAM_VALUE (``param_index`` INT16_MAX, "_HASH_CHECK") is not
sent: ground stations then simply download the whole list, which is small here.

Addressing: requests are served when ``target_system`` is ours or 0 and ``target_component``
is ours or ``MAV_COMP_ID_ALL`` (0); all ``PARAM_VALUE`` output is broadcast
(:meth:`Outbox.send`), as the spec requires. Names are 16 characters, NUL-padded when
shorter; both ``str`` and ``bytes`` ``param_id`` values are accepted.
"""

from __future__ import annotations

import struct

import numpy as np

from autopilot.mavlink.service import Outbox, Peer, addressed_to_us, mavlink
from autopilot.params.store import ParamError, ParamStore

__all__ = ["ParamService", "decode_param_id", "param_value_msg", "PARAM_ID_LEN", "STATUSTEXT_LEN"]

PARAM_ID_LEN = 16  # char[16] in PARAM_* messages
STATUSTEXT_LEN = 50  # char[50] in STATUSTEXT

# param_type -> struct format for the bytewise decode of PARAM_SET.param_value
_BYTEWISE_INT = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}
_INT_BYTES = {"<B": 1, "<b": 1, "<H": 2, "<h": 2, "<I": 4, "<i": 4}


def decode_param_id(raw) -> str:
    """The parameter name from a ``param_id`` field (``str`` or ``bytes``, NUL-padded or not)."""
    if isinstance(raw, (bytes, bytearray)):
        raw = bytes(raw).split(b"\x00", 1)[0].decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0][:PARAM_ID_LEN]


def param_value_msg(store: ParamStore, index: int, value: float | None = None
                    ) -> mavlink.MAVLink_param_value_message:
    """``PARAM_VALUE`` for the parameter at ``index`` (REAL32, with count and index), carrying
    ``value`` if given, else the stored value."""
    name = store.name_at(index)
    return mavlink.MAVLink_param_value_message(
        param_id=name.encode("ascii"),
        param_value=store[name] if value is None else value,
        param_type=mavlink.MAV_PARAM_TYPE_REAL32,
        param_count=len(store),
        param_index=index,
    )


def _statustext(text: str, severity: int = mavlink.MAV_SEVERITY_ERROR) -> mavlink.MAVLink_statustext_message:
    body = text[:STATUSTEXT_LEN].encode("ascii", "replace")
    return mavlink.MAVLink_statustext_message(severity=severity, text=body)


def _decode_set_value(value: float, param_type: int) -> float:
    """The number a PARAM_SET carries, per its declared ``param_type`` (bytewise encoding)."""
    if param_type in (mavlink.MAV_PARAM_TYPE_REAL32, 0):  # 0: unset by sloppy senders
        return float(value)
    fmt = _BYTEWISE_INT.get(param_type)
    if fmt is None:
        raise ParamError(f"param_type {param_type} unsupported (parameters are REAL32)")
    raw = struct.pack("<f", np.float32(value))
    return float(struct.unpack(fmt, raw[: _INT_BYTES[fmt]])[0])


class ParamService:
    """The parameter protocol over a :class:`ParamStore` (see the module docstring).

    Parameters
    ----------
    store : the parameter store (its index order is the wire order).
    outbox : where messages go; all PARAM_VALUE output is broadcast.
    sysid, compid : our system and component id (requests for others are ignored).
    rate_per_tick : PARAM_VALUE messages sent per :meth:`tick` while a list is streaming.
        At a 100 Hz vehicle step, 25 per tick streams 2500 parameters/s of vehicle time.
    param_error : also answer refusals with the (work-in-progress) PARAM_ERROR message.
    """

    def __init__(self, store: ParamStore, outbox: Outbox, sysid: int, compid: int, rate_per_tick: int,
                 *, param_error: bool = True):
        if rate_per_tick < 1:
            raise ValueError(f"rate_per_tick must be >= 1, got {rate_per_tick}")
        self.store = store
        self.outbox = outbox
        self.sysid = sysid
        self.compid = compid
        self.rate_per_tick = int(rate_per_tick)
        self.param_error = param_error
        self._next_index: int | None = None  # next index of a streaming list, None when idle
        self._announced = False  # set by the change listener during a PARAM_SET
        self._peer: Peer | None = None  # the requester being answered (for PARAM_ERROR)
        self._src = (0, 0)
        #: Changes whose echo waits for the coalesced writer: (generation, index, value).
        self._unsaved: list[tuple[int, int, float]] = []
        store.on_change(self._on_store_change)

    # --- Service interface ------------------------------------------------------------------
    def handle(self, msg: mavlink.MAVLink_message, peer: Peer, now_us: int) -> bool:
        """Consume PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET addressed to us."""
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return False
        if not addressed_to_us(msg.target_system, msg.target_component, self.sysid, self.compid):
            return False
        self._peer, self._src = peer, (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "PARAM_REQUEST_LIST":
            self._next_index = 0
        elif kind == "PARAM_REQUEST_READ":
            self._read(msg)
        else:
            self._set(msg)
        return True

    def tick(self, now_us: int) -> None:
        """Echo the changes the values file now holds; send the next ``rate_per_tick``
        PARAM_VALUEs of a streaming list."""
        if self._unsaved:
            self._echo_saved()
        if self._next_index is None:
            return
        end = min(self._next_index + self.rate_per_tick, len(self.store))
        for i in range(self._next_index, end):
            self.outbox.send(param_value_msg(self.store, i))
        self._next_index = end if end < len(self.store) else None

    @property
    def streaming(self) -> bool:
        """True while a PARAM_REQUEST_LIST answer is still being sent."""
        return self._next_index is not None

    # --- operations -------------------------------------------------------------------------
    def _read(self, msg) -> None:
        name = decode_param_id(msg.param_id)
        index = int(msg.param_index)
        if index >= 0:
            if index >= len(self.store):
                last = len(self.store) - 1
                self._refuse_unknown(f"Param index {index} out of range (0..{last})", name, index)
                return
        elif name not in self.store:
            self._refuse_unknown(f"Param {name!r} unknown", name, index)
            return
        else:
            index = self.store.index(name)
        self.outbox.send(param_value_msg(self.store, index))

    def _set(self, msg) -> None:
        name = decode_param_id(msg.param_id)
        if name not in self.store:
            self._refuse_unknown(f"Param set: {name!r} unknown", name, -1)
            return
        index = self.store.index(name)
        self._announced = False
        try:
            value = _decode_set_value(msg.param_value, int(msg.param_type))
            self.store.set(name, value)
        except ParamError as exc:
            self.outbox.send(_statustext(str(exc)))  # names the parameter and why; fits in 50 chars
            if self.param_error:
                self._send_param_error(name, -1, mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
        if not self._announced:  # unchanged (refused, or the same value): echo the stored value
            self.outbox.send(param_value_msg(self.store, index))
        elif self.store.specs[name].reboot:  # stored, but read only at start (design.md §6.2)
            self.outbox.send(_statustext(f"{name} set: applies after a restart",
                                         mavlink.MAV_SEVERITY_WARNING))
        self._announced = False

    def _on_store_change(self, name: str, value: float) -> None:
        """A parameter changed (by any path): broadcast it, as the spec asks; with a coalesced
        writer, once the values file holds it (:meth:`_echo_saved`)."""
        index = self.store.index(name)
        if self.store.writer is not None and self.store.persist:
            self._unsaved.append((self.store.change_gen, index, value))
        else:
            self.outbox.send(param_value_msg(self.store, index))
        self._announced = True

    def _echo_saved(self) -> None:
        """PARAM_VALUE for each change whose generation the writer has settled (design.md §6.2):
        an echo means the value is on disk; a failed write is said with the echo (the value
        applies) and retried by the writer."""
        writer = self.store.writer
        settled = writer.settled_gen
        n = 0
        while n < len(self._unsaved) and self._unsaved[n][0] <= settled:
            n += 1
        if n == 0:
            return
        done, self._unsaved = self._unsaved[:n], self._unsaved[n:]
        if done[-1][0] > writer.written_gen and writer.error:
            self.outbox.send(_statustext(f"Param not saved: {writer.error}"))
        for _, index, value in done:
            self.outbox.send(param_value_msg(self.store, index, value))

    def _refuse_unknown(self, text: str, name: str, index: int) -> None:
        self.outbox.send(_statustext(text))
        if self.param_error:
            self._send_param_error(name, index, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST)

    def _send_param_error(self, name: str, index: int, error: int) -> None:
        msg = mavlink.MAVLink_param_error_message(
            target_system=self._src[0], target_component=self._src[1],
            param_id=name.encode("ascii", "replace"), param_index=max(-1, min(index, 32767)), error=error)
        if self._peer is None:
            self.outbox.send(msg)
        else:
            self.outbox.reply(self._peer, msg)
