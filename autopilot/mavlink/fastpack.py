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
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["payload", "trimmed_payload"]


def _return_payload(mav, crc_extra, payload, force_mavlink1=False):
    return payload


def payload(msg: mavlink.MAVLink_message) -> bytes:
    """The full (untrimmed) payload of ``msg``, as its pymavlink ``pack`` builds it."""
    msg._pack = _return_payload  # an instance attribute shadows MAVLink_message._pack for this call
    try:
        return msg.pack(None)
    finally:
        del msg._pack


def trimmed_payload(msg: mavlink.MAVLink_message) -> bytes:
    """:func:`payload` with MAVLink 2's trailing zero bytes removed (at least one byte kept)."""
    p = payload(msg)
    return p.rstrip(b"\x00") or p[:1]
