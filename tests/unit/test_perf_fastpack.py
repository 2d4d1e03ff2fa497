"""fastpack.payload + framing.frame give every message of the dialect byte for byte as pymavlink does."""

from __future__ import annotations

import math
import random

import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.fastpack import payload, trimmed_payload
from autopilot.mavlink.framing import frame

_INT_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
               "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
               "uint64_t": (0, 2**64 - 1)}


def _value(rng: random.Random, ftype: str, zero: bool):
    if ftype in ("float", "double"):
        return 0.0 if zero else rng.choice([rng.uniform(-1e4, 1e4), math.nan, -0.0, 1e-30])
    lo, hi = _INT_RANGES[ftype]
    return 0 if zero else rng.randint(lo, hi)


def _random_message(cls, rng: random.Random, zero_tail: bool):
    args = []
    n = len(cls.fieldnames)
    alens = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # array_lengths is in wire order
    for k, (name, ftype) in enumerate(zip(cls.fieldnames, cls.fieldtypes)):
        alen = alens[name]
        zero = zero_tail and k >= n // 2
        if ftype == "char":
            length = alen or 1
            text = "" if zero else "".join(rng.choice("abcXYZ_09") for _ in range(rng.randint(0, length)))
            args.append(text.encode())
        elif alen:
            args.append([_value(rng, ftype, zero) for _ in range(alen)])
        else:
            args.append(_value(rng, ftype, zero))
    return cls(*args)


@pytest.mark.parametrize("zero_tail", [False, True])
def test_every_dialect_message_frames_as_pymavlink_packs_it(zero_tail):
    rng = random.Random(4)
    for msg_id, cls in sorted(mavlink.mavlink_map.items()):
        for _ in range(3):
            msg = _random_message(cls, rng, zero_tail)
            seq, sysid, compid = rng.randint(0, 255), rng.randint(1, 255), rng.randint(0, 255)
            body = trimmed_payload(msg)
            full = payload(msg)
            mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
            mav.seq = seq
            want = msg.pack(mav)
            assert msg.get_msgId() == msg_id
            assert frame(body, msg_id, cls.crc_extra, seq, sysid, compid) == want, cls.__name__
            assert len(full) == cls.unpacker.size and full.startswith(body)
            assert "_pack" not in vars(msg)  # the message is left as it was


def test_an_all_zero_payload_keeps_one_byte():
    msg = mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0)
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    assert trimmed_payload(msg) == b"\x00"
    assert frame(trimmed_payload(msg), 0, msg.crc_extra, 0, 1, 1) == msg.pack(mav)
