"""The performance fast paths give exactly what the paths they replace give, bit for bit (see bench/)."""

from __future__ import annotations

import numpy as np
from sensor_frames import random_frames

from autopilot.control.filters import LowPass2
from autopilot.mavlink.messages import MessageRegistry
from autopilot.mavlink.service import Outbox


def test_filter_update_lists_matches_update_derivative_and_midpoint_bit_for_bit():
    rng = np.random.default_rng(3)
    a, b = LowPass2(20.0, 0.01, 12), LowPass2(20.0, 0.01, 12)
    x0 = rng.normal(size=12)
    a.reset(x0)
    b.reset(x0)
    for _ in range(50):
        x = rng.normal(size=12)
        y = a.update(x)
        yl, ypl = b.update_lists(x.tolist())
        assert yl == y.tolist()
        inv = 1.0 / 0.01
        assert [(u - v) * inv for u, v in zip(yl, ypl)] == a.derivative().tolist()
        assert [0.5 * (u + v) for u, v in zip(yl, ypl)] == a.midpoint().tolist()


def test_ekf_status_reports_the_values_of_health():
    from core_sim import core_at_hover

    core, plant = core_at_hover()
    frame = plant.frame()
    for _ in range(300):
        out = core.step(frame, None, armed=True)
        frame = plant.step(out.cmd)
        if core.aligned:
            s, h = core.ekf.status(), core.ekf.health()
            assert (s.diverged, s.starved, s.starved_imu, s.starved_fix, s.reason) == (
                h.diverged, h.starved, h.starved_imu, h.starved_fix, h.diverged_reason)
            assert np.array_equal(s.cov_diag, h.cov_diag)
            np.testing.assert_equal(s.fix_ratio, h.fix.test_ratio)
            np.testing.assert_equal(s.mag_ratio, h.mag.test_ratio)
            assert core.estimator_ok == (not (h.diverged or h.starved))
    assert core.aligned


def test_registry_rate_cache_follows_invalidation():
    rate = {"hz": 10.0}
    outbox = Outbox()
    reg = MessageRegistry(outbox)
    reg.register_stream(30, lambda now: [now], lambda: rate["hz"])
    reg.use_rate_cache(True)
    assert reg.interval_us(30) == 100_000
    rate["hz"] = 50.0
    assert reg.interval_us(30) == 100_000      # cached until told
    reg.invalidate_rates()
    assert reg.interval_us(30) == 20_000
    assert reg.set_interval(30, 5_000) == 0     # an explicit interval still wins
    assert reg.interval_us(30) == 5_000
    for t in range(0, 20_001, 1_000):
        reg.tick(t)
    sent = [m for _, m in outbox.drain()]
    assert sent == list(range(0, 20_001, 5_000))


# --- simulator link: direct struct packing and raw decoding against pymavlink ------------------

def test_encode_frame_bytes_is_byte_for_byte_pymavlink():
    from autopilot.mavlink.framing import new_parser, pack
    from autopilot.mavlink.hil_codec import HilCodec
    from autopilot.model.geo import Home

    codec = HilCodec(Home(47.397742, 8.545594, 488.0))
    slow, fast = new_parser(7, 8), new_parser(7, 8)
    for k, f in enumerate(random_frames()):
        args = (float(k) * 0.37, k % 3 != 0, k % 7 == 0)
        ref = b"".join(pack(slow, m) for m in codec.encode_frame(f, *args))
        assert codec.encode_frame_bytes(fast, f, *args) == ref
        assert fast.seq == slow.seq


def test_raw_decoders_give_what_the_message_decoders_give():
    from autopilot.mavlink.framing import WireParser, new_parser
    from autopilot.mavlink.hil_codec import HilCodec, mavlink
    from autopilot.model.geo import Home

    codec = HilCodec(Home(47.397742, 8.545594, 488.0))
    tx = new_parser(1, 1)
    ids = frozenset((mavlink.MAVLINK_MSG_ID_HIL_SENSOR, mavlink.MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE,
                     mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION))
    obj, raw = WireParser(new_parser(2, 2)), WireParser(new_parser(2, 2), raw_ids=ids)
    for f in random_frames():
        data = codec.encode_frame_bytes(tx, f, 1.0)
        msgs, bad = obj.parse(data)
        items, bad_raw = raw.parse(data)
        assert bad == bad_raw == 0 and len(msgs) == len(items)
        by_id = {m.get_msgId(): m for m in msgs}
        raw_by_id = {(it[0] if type(it) is tuple else it.get_msgId()): it for it in items}
        sensor = by_id[mavlink.MAVLINK_MSG_ID_HIL_SENSOR]
        fix = by_id.get(mavlink.MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE)
        gps = by_id.get(mavlink.MAVLINK_MSG_ID_HIL_GPS)
        truth = codec.decode_truth(by_id[mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION])
        truth_raw = codec.decode_truth_raw(raw_by_id[mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION][1])
        a = codec.decode_frame(sensor, fix, gps, truth)
        rfix = raw_by_id.get(mavlink.MAVLINK_MSG_ID_VISION_POSITION_ESTIMATE)
        b = codec.decode_frame_raw(raw_by_id[mavlink.MAVLINK_MSG_ID_HIL_SENSOR][1],
                                   None if rfix is None else rfix[1], gps, truth_raw)
        _assert_same(a, b)


def _assert_same(a, b):
    import dataclasses

    assert type(a) is type(b)
    if dataclasses.is_dataclass(a):
        for fld in dataclasses.fields(a):
            _assert_same(getattr(a, fld.name), getattr(b, fld.name))
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes()           # bit for bit, NaNs included
    elif isinstance(a, float):
        assert np.array([a]).tobytes() == np.array([b]).tobytes()
    else:
        assert a == b


def test_actuator_bytes_and_raw_decoding_match_pymavlink():
    from autopilot.mavlink.framing import WireParser, new_parser, pack
    from autopilot.mavlink.hil_codec import (
        decode_actuators,
        decode_actuators_raw,
        encode_actuators,
        encode_actuators_bytes,
        mavlink,
    )
    from autopilot.model.datatypes import ActuatorCommand

    rng = np.random.default_rng(9)
    slow, fast = new_parser(1, 1), new_parser(1, 1)
    obj = WireParser(new_parser(2, 2))
    raw = WireParser(new_parser(2, 2), raw_ids=frozenset((mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,)))
    for k in range(300):
        c = rng.normal(scale=0.8, size=5).tolist()
        if k % 11 == 0:
            c[k % 5] = float("nan")
        if k % 13 == 0:
            c = [0.0] * 5
        cmd = ActuatorCommand(10_000 * k, *c, armed=bool(k % 2))
        data = encode_actuators_bytes(fast, cmd)
        assert data == pack(slow, encode_actuators(cmd))
        (m,), _ = obj.parse(data)
        ((mid, t),), _ = raw.parse(data)
        assert decode_actuators_raw(t) == decode_actuators(m)

