"""Unsigned MAVLink 2 framing of any pymavlink message without pymavlink's per-frame overhead.

Every generated pymavlink message class packs as
``self._pack(mav, self.crc_extra, self.unpacker.pack(<fields>))``: the struct packing of the
payload is message-specific and cheap; the framing in ``MAVLink_message._pack`` (trailing-zero
trim, header object, CRC object, bookkeeping on the message) is generic and costs more than the
payload. :func:`payload` takes the payload exactly as pymavlink packs it (by shadowing ``_pack``
for one call), and :func:`autopilot.mavlink.framing.frame` frames it as ``_pack`` does for an
unsigned link, with the header struct and ``fastcrc`` (as it frames the HIL messages).
The ground-station links frame each outgoing message once per link (own sequence number) from
one payload. Byte equality with ``msg.pack(mav)`` is tested for every message of the dialect
(``tests/unit/test_perf_fastpack.py``). Signed links keep pymavlink's packing.

Packing never raises (design.md §6.3): a message whose fields do not fit their types (an int16
velocity of 1e6 cm/s, NaN in an integer, a float beyond float32) is made :func:`packable` (each
field converted by :func:`autopilot.mavlink.wire_ints.field_value`) and packed again.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.wire_ints import field_value

__all__ = ["payload", "trimmed_payload", "packable", "PACK_ERRORS"]

#: What struct packing raises for a value that does not fit its field.
PACK_ERRORS = (struct.error, OverflowError, ValueError, TypeError)


def _return_payload(mav, crc_extra, payload, force_mavlink1=False):
    return payload


def payload(msg: mavlink.MAVLink_message) -> bytes:
    """The full (untrimmed) payload of ``msg``, as its pymavlink ``pack`` builds it (after
    :func:`packable` if a field does not fit)."""
    msg._pack = _return_payload  # an instance attribute shadows MAVLink_message._pack for this call
    try:
        try:
            return msg.pack(None)
        except PACK_ERRORS:
            return packable(msg).pack(None)
    finally:
        del msg._pack


def packable(msg: mavlink.MAVLink_message) -> mavlink.MAVLink_message:
    """``msg`` with every field converted in place to a value its type packs (clamped integers,
    saturated floats: :func:`autopilot.mavlink.wire_ints.field_value`); returns ``msg``."""
    lengths = dict(zip(msg.ordered_fieldnames, msg.array_lengths))  # array_lengths is in wire order
    for name, ftype in zip(msg.fieldnames, msg.fieldtypes):
        if ftype == "char":  # packed from the raw bytes the constructor kept
            continue
        v = getattr(msg, name)
        n = lengths[name]
        if n:
            vals = list(v) if isinstance(v, (list, tuple)) else [v] * n
            setattr(msg, name, [field_value(x, ftype) for x in (vals + [0] * n)[:n]])
        else:
            setattr(msg, name, field_value(v, ftype))
    return msg


def trimmed_payload(msg: mavlink.MAVLink_message) -> bytes:
    """:func:`payload` with MAVLink 2's trailing zero bytes removed (at least one byte kept)."""
    p = payload(msg)
    return p.rstrip(b"\x00") or p[:1]
