"""The simulator-link codec: round trips, frames and PX4 bit masks (design.md §2, §6.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_frames import G, make_frame

from autopilot.mavlink.framing import WireParser, new_parser, pack, parse_datagram
from autopilot.mavlink.hil_codec import (
    FIELDS_ACCEL,
    FIELDS_BARO,
    FIELDS_GYRO,
    FIELDS_MAG,
    LOCKSTEP_FLAG,
    HilCodec,
    decode_actuators,
    encode_actuators,
    mavlink,
)
from autopilot.model import frames
from autopilot.model.datatypes import (
    ActuatorCommand,
    ImuSample,
    MagSample,
)
from autopilot.model.geo import Home

HOME = Home(51.0784, -114.1340, 1111.0)
F32 = 1e-6  # relative float32 precision, with margin


def wire(msg, sysid=1, compid=51):
    """Pack and parse back, as the far end would see it."""
    tx = new_parser(sysid, compid)
    msgs, bad = parse_datagram(new_parser(0, 0), msg.pack(tx))
    assert bad == 0 and len(msgs) == 1
    return msgs[0]


def test_at_rest_level_the_accelerometer_reads_minus_g_frd():
    imu = ImuSample(0, np.zeros(3), np.array([0.0, 0.0, G]))  # specific force up, in B
    msg = wire(HilCodec(HOME).encode_sensor(imu, None, None))
    assert (msg.xacc, msg.yacc) == (0.0, 0.0)
    assert msg.zacc == pytest.approx(-G, rel=F32)


def test_body_vectors_are_frd_on_the_wire():
    imu = ImuSample(0, np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0]))
    msg = HilCodec(HOME).encode_sensor(imu, MagSample(0, np.array([0.2, 0.1, -0.4])), None)
    assert (msg.xgyro, msg.ygyro, msg.zgyro) == (0.1, -0.2, -0.3)
    assert (msg.xacc, msg.yacc, msg.zacc) == (1.0, -2.0, -3.0)
    assert (msg.xmag, msg.ymag, msg.zmag) == (0.2, -0.1, 0.4)


@pytest.mark.parametrize("mag,baro,bits", [
    (False, False, 0b111111),
    (True, False, 0b111111111),
    (False, True, 0b1101000111111),
    (True, True, 0b1101111111111),
])
def test_fields_updated_sets_exactly_the_px4_bits_of_what_was_sampled(mag, baro, bits):
    f = make_frame(with_mag=mag, with_baro=baro)
    msg = HilCodec(HOME).encode_sensor(f.imu, f.mag, f.baro)
    assert msg.fields_updated == bits
    assert FIELDS_ACCEL == 0b111 and FIELDS_GYRO == 0b111000
    assert FIELDS_MAG == 0b111000000 and FIELDS_BARO == 0b1101000000000
    imu, m, b = HilCodec(HOME).decode_sensor(wire(msg))
    assert (m is not None) == mag and (b is not None) == baro


def test_sensor_round_trip_within_float32():
    f = make_frame()
    codec = HilCodec(HOME, sensor_id=2)
    msg = wire(codec.encode_sensor(f.imu, f.mag, f.baro))
    assert msg.time_usec == f.time_us and msg.id == 2
    imu, mag, baro = codec.decode_sensor(msg)
    assert imu.time_us == f.time_us
    np.testing.assert_allclose(imu.gyro_B, f.imu.gyro_B, rtol=F32, atol=1e-9)
    np.testing.assert_allclose(imu.accel_B, f.imu.accel_B, rtol=F32, atol=1e-9)
    np.testing.assert_allclose(mag.field_B, f.mag.field_B, rtol=F32, atol=1e-9)
    assert baro.pressure_hpa == pytest.approx(f.baro.pressure_hpa, rel=F32)
    # pressure_alt is AMSL in float32: 1e-4 m resolution at 1.1 km, far below baro noise
    assert baro.alt_m == pytest.approx(f.baro.alt_m, abs=2e-4)
    assert msg.pressure_alt == pytest.approx(HOME.alt_m + f.baro.alt_m, abs=2e-4)


def test_the_fixs_reset_counter_goes_over_the_wire_both_ways():
    # design.md §5.3: a source that re-localises increments it; the estimator re-anchors on it
    import dataclasses

    f = make_frame()
    codec = HilCodec(HOME)
    fix = dataclasses.replace(f.fix, reset_counter=7)
    msg = wire(codec.encode_fix(fix))
    assert msg.reset_counter == 7 and codec.decode_fix(msg).reset_counter == 7
    assert codec.decode_fix(wire(codec.encode_fix(f.fix))).reset_counter == 0


def test_fix_is_ned_with_nan_attitude_and_the_position_variances():
    f = make_frame()
    codec = HilCodec(HOME)
    msg = wire(codec.encode_fix(f.fix, reset_counter=3))
    assert msg.usec == f.fix.time_us and msg.reset_counter == 3
    assert (msg.x, msg.y, msg.z) == pytest.approx((3.19, 1.69, -2.41), rel=F32)
    assert all(math.isnan(a) for a in (msg.roll, msg.pitch, msg.yaw))
    c = msg.covariance
    assert [c[0], c[6], c[11]] == pytest.approx([1e-4] * 3, rel=F32)
    assert all(math.isnan(c[k]) for k in (15, 18, 20))
    assert all(c[k] == 0.0 for k in range(21) if k not in (0, 6, 11, 15, 18, 20))
    fix = codec.decode_fix(msg)
    np.testing.assert_allclose(fix.pos_W, f.fix.pos_W, rtol=F32)
    np.testing.assert_allclose(fix.var_m2, f.fix.var_m2, rtol=F32)


def test_gps_round_trip_within_wire_resolution():
    f = make_frame()
    codec = HilCodec(HOME)
    msg = wire(codec.encode_gps(f.gps))
    assert msg.fix_type == 3
    assert msg.vn == 50 and msg.ve == 25 and msg.vd == -10  # NED cm/s of W (0.5, -0.25, 0.1)
    assert msg.cog == round(math.degrees(math.atan2(0.25, 0.5)) * 100)
    g = codec.decode_gps(msg)
    assert g.time_us == f.gps.time_us
    assert g.lat_deg == pytest.approx(f.gps.lat_deg, abs=1e-7)
    assert g.lon_deg == pytest.approx(f.gps.lon_deg, abs=1e-7)
    assert g.alt_m == pytest.approx(f.gps.alt_m, abs=1e-3)
    np.testing.assert_allclose(g.vel_W, f.gps.vel_W, atol=0.005)
    assert (g.eph_m, g.epv_m) == pytest.approx((0.8, 1.2))


def test_truth_round_trip_float32_attitude_and_wire_quantised_motion():
    f = make_frame()
    codec = HilCodec(HOME)
    msg = wire(codec.encode_truth(f.truth, airspeed_mps=3.0))
    assert msg.true_airspeed == 300
    # NED/FRD on the wire
    q_ned = frames.quat_ned_from_w(f.truth.q_WB)
    np.testing.assert_allclose(msg.attitude_quaternion, q_ned, rtol=F32, atol=1e-7)
    assert (msg.rollspeed, msg.pitchspeed, msg.yawspeed) == pytest.approx((0.01, 0.3, -0.2), rel=F32)
    assert (msg.vx, msg.vy, msg.vz) == (50, 25, -10)
    assert msg.alt == round((HOME.alt_m + 2.4) * 1000)
    t = codec.decode_truth(msg)
    assert t.time_us == f.truth.time_us
    np.testing.assert_allclose(t.q_WB, f.truth.q_WB, rtol=F32, atol=1e-7)
    np.testing.assert_allclose(t.omega_B, f.truth.omega_B, rtol=F32, atol=1e-8)
    np.testing.assert_allclose(t.pos_W[:2], f.truth.pos_W[:2], atol=0.007)   # 1e-7 deg
    assert t.pos_W[2] == pytest.approx(f.truth.pos_W[2], abs=5e-4)           # 1 mm
    np.testing.assert_allclose(t.vel_W, f.truth.vel_W, atol=0.005)           # 1 cm/s
    np.testing.assert_allclose(t.accel_W, f.truth.accel_W, atol=0.005)       # 1 mG


def test_precise_truth_round_trip_within_float32_and_its_place_in_the_step():
    f = make_frame()
    codec = HilCodec(HOME)
    msg = wire(codec.encode_truth_odometry(f.truth))
    assert msg.frame_id == msg.child_frame_id == mavlink.MAV_FRAME_LOCAL_NED
    assert (msg.x, msg.y, msg.z) == pytest.approx((3.2, 1.7, -2.4), rel=F32)
    t = codec.decode_truth_odometry(msg, f.truth.accel_W)
    for a, b in ((t.pos_W, f.truth.pos_W), (t.vel_W, f.truth.vel_W), (t.q_WB, f.truth.q_WB),
                 (t.omega_B, f.truth.omega_B)):
        np.testing.assert_allclose(a, b, rtol=F32, atol=1e-7)
    names = [m.get_type() for m in codec.encode_frame(f, precise_truth=True)]
    assert names[-3:] == ["HIL_STATE_QUATERNION", "ODOMETRY", "HIL_SENSOR"]


def test_euler_angles_of_decoded_truth_match_the_paper_frames():
    f = make_frame()
    codec = HilCodec(HOME)
    t = codec.decode_truth(wire(codec.encode_truth(f.truth)))
    assert frames.euler_from_quat(t.q_WB) == pytest.approx((0.1, -0.2, 0.7), abs=1e-6)


def test_frame_messages_go_fix_gps_truth_then_hil_sensor_last():
    codec = HilCodec(HOME)
    names = [m.get_type() for m in codec.encode_frame(make_frame())]
    assert names == ["VISION_POSITION_ESTIMATE", "HIL_GPS", "HIL_STATE_QUATERNION", "HIL_SENSOR"]
    names = [m.get_type() for m in codec.encode_frame(make_frame(with_fix=False, with_gps=False))]
    assert names == ["HIL_STATE_QUATERNION", "HIL_SENSOR"]


def test_decode_frame_rebuilds_the_sensor_frame():
    f = make_frame()
    codec = HilCodec(HOME)
    fix, gps, hsq, sens = [wire(m) for m in codec.encode_frame(f)]
    back = codec.decode_frame(sens, fix, gps, codec.decode_truth(hsq))
    assert back.time_us == f.time_us and back.fix.time_us == f.fix.time_us
    assert back.gps.time_us == f.gps.time_us and back.truth.time_us == f.truth.time_us
    no_truth = codec.decode_frame(sens)
    assert no_truth.truth.time_us == -1 and np.all(np.isnan(no_truth.truth.pos_W))


@pytest.mark.parametrize("armed", [True, False])
def test_actuator_round_trip_channel_map_armed_flag_and_lockstep(armed):
    cmd = ActuatorCommand(4_560_000, 0.61, -0.3, 0.59, 0.1, -0.2, armed)
    msg = wire(encode_actuators(cmd))
    assert list(msg.controls[:5]) == pytest.approx([0.61, -0.3, 0.59, 0.1, -0.2], rel=F32)
    assert all(c == 0.0 for c in msg.controls[5:])
    assert bool(msg.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED) == armed
    assert msg.flags & LOCKSTEP_FLAG == 1
    back = decode_actuators(msg)
    assert back.time_us == cmd.time_us and back.armed == armed
    np.testing.assert_allclose(back.as_array(), cmd.as_array(), rtol=F32)


def test_decoded_actuators_are_finite_and_within_range():
    msg = mavlink.MAVLink_hil_actuator_controls_message(
        10, [math.nan, 5.0, -1.0, math.inf, -3.0] + [0.0] * 11, 0, 1)
    cmd = decode_actuators(msg)
    assert (cmd.w1, cmd.tail, cmd.w3, cmd.a1, cmd.a3) == (0.0, 1.0, 0.0, 0.0, -1.0)
    assert not cmd.armed


def test_parse_datagram_counts_garbage_and_truncation_without_raising():
    mav = new_parser(0, 0)
    good = encode_actuators(ActuatorCommand(1, 0, 0, 0, 0, 0, False)).pack(new_parser(1, 1))
    assert parse_datagram(mav, b"\x00\x01garbage")[1] >= 1
    assert parse_datagram(mav, good[:20]) == ([], 1)
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    assert parse_datagram(mav, bytes(bad_crc))[1] >= 1
    msgs, bad = parse_datagram(mav, good)  # the parser recovered
    assert bad == 0 and msgs[0].get_type() == "HIL_ACTUATOR_CONTROLS"


def _all_link_messages():
    codec = HilCodec(HOME)
    msgs = codec.encode_frame(make_frame(), precise_truth=True)
    msgs.append(encode_actuators(ActuatorCommand(4_560_000, 0.61, -0.3, 0.59, 0.1, -0.2, True)))
    msgs.append(encode_actuators(ActuatorCommand(0, 0.0, 0.0, 0.0, 0.0, 0.0, False)))
    msgs.append(mavlink.MAVLink_heartbeat_message(15, 0, 0, 0, 4, 3))
    msgs.append(mavlink.MAVLink_statustext_message(6, b"not on the fast path"))
    return msgs


def test_fast_wire_parser_agrees_with_pymavlink_field_for_field():
    tx = new_parser(7, 51)
    data = [pack(tx, m) for m in _all_link_messages()]
    fast = WireParser(new_parser(0, 0))
    for d in data:
        (ref,), bad_ref = parse_datagram(new_parser(0, 0), d)
        (got,), bad = fast.parse(d)
        assert bad == bad_ref == 0
        assert got.get_type() == ref.get_type() and got.get_msgId() == ref.get_msgId()
        assert (got.get_srcSystem(), got.get_srcComponent(), got.get_seq()) == (7, 51, ref.get_seq())
        assert got.get_payload() == ref.get_payload()
        for name in ref.get_fieldnames():
            a, b = getattr(got, name), getattr(ref, name)
            assert a == b or (a != a and b != b) or np.allclose(a, b, equal_nan=True), name
    # several messages in one datagram, garbage between them
    msgs, bad = fast.parse(b"".join(data[:3]) + b"\x01\x02" + data[3])
    assert [m.get_type() for m in msgs][:3] == [m.get_type() for m in _all_link_messages()[:3]]
    assert bad >= 1


def test_fast_wire_parser_rejects_bad_crc_and_truncation():
    good = pack(new_parser(1, 1), encode_actuators(ActuatorCommand(5, 0.5, 0, 0.5, 0, 0, True)))
    fast = WireParser(new_parser(0, 0))
    broken = bytearray(good)
    broken[15] ^= 0x40
    assert fast.parse(bytes(broken)) == ([], 1)
    assert fast.parse(good[:-3])[0] == []
    assert fast.parse(good[:-3])[1] >= 1
    assert fast.parse(good)[0][0].time_usec == 5


def test_fast_wire_parser_builds_the_instance_pymavlink_builds():
    """The fast path fills a bare instance instead of running the generated constructor: the
    instance dict (fields, bookkeeping, header) is the one pymavlink's own parser leaves."""
    from autopilot.mavlink.gcs_link import _FAST_RX

    extra = [mavlink.MAVLink_set_position_target_local_ned_message(5, 1, 1, 1, 0b110111000111, *range(11)),
             mavlink.MAVLink_set_attitude_target_message(5, 1, 1, 7, [0.9, 0.1, 0.3, 0.2], 0.1, -0.2, 0.3,
                                                         0.5)]
    tx = new_parser(7, 51)
    for parser, msgs in ((WireParser(new_parser(0, 0)), _all_link_messages()),
                         (WireParser(new_parser(0, 0), specs=_FAST_RX), extra)):
        for m in msgs:
            d = pack(tx, m)
            (ref,), _ = parse_datagram(new_parser(0, 0), d)
            (got,), _ = parser.parse(d)
            a, b = dict(vars(got)), dict(vars(ref))
            assert vars(a.pop("_header")) == vars(b.pop("_header")), ref.get_type()
            assert a.keys() == b.keys(), ref.get_type()
            for k in b:
                same = a[k] == b[k] or (a[k] != a[k] and b[k] != b[k])
                assert same or np.allclose(a[k], b[k], equal_nan=True), (ref.get_type(), k)


def _edge_values():
    rng = np.random.default_rng(21)
    edges = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -5e-324, 0.5, -0.5, 1.5, 2.5, -2.5,
             1.0, -1.0, 1.0 + 1e-16, -1.0 - 1e-16, 0.9999999999999999, 1e300, -1e300]
    for m in (32767.0, 65534.0, 65535.0):
        edges += [m + d for d in (-1.5, -0.5, 0.0, 0.4999999, 0.5, 0.5000001, 1.0)]
        edges += [-v for v in edges[-7:]]
    return edges + rng.uniform(-7e4, 7e4, 20_000).tolist() + (rng.integers(-7e4, 7e4, 5_000) + 0.5).tolist()


def test_wire_integer_rounding_is_the_clamped_int_of_round():
    """_i16 / _u16: int(round(x)) clamped to the field (0 / 65534 for non-finite), as ints."""
    from autopilot.mavlink.hil_codec import _i16, _u16

    for x in _edge_values():
        i = max(-32767, min(32767, int(round(x)) if math.isfinite(x) else 0))
        u = max(0, min(65534, int(round(x)) if math.isfinite(x) else 65535))
        assert _i16(x) == i and type(_i16(x)) is int, x
        assert _u16(x) == u and type(_u16(x)) is int, x


def _finite_clip(v: float, lo: float, hi: float) -> float:
    """The reference clip: min/max for finite ``v``, 0 otherwise."""
    return min(hi, max(lo, v)) if math.isfinite(v) else 0.0


def test_raw_actuator_clips_are_min_max_bit_for_bit_signed_zeros_included():
    from autopilot.mavlink.hil_codec import _sym_clip, _unit_clip

    bits = lambda v: np.array([v]).tobytes()  # noqa: E731
    for x in _edge_values() + np.random.default_rng(4).uniform(-2.0, 2.0, 20_000).tolist():
        assert bits(_unit_clip(x)) == bits(_finite_clip(x, 0.0, 1.0)), x
        assert bits(_sym_clip(x)) == bits(_finite_clip(x, -1.0, 1.0)), x


def test_encode_frame_bytes_matches_pymavlink_at_the_edges_of_the_integer_fields():
    """Velocities and accelerations past int16, NaN and inf in the truth: the same bytes both ways."""
    codec = HilCodec(HOME)
    slow, fast = new_parser(3, 4), new_parser(3, 4)
    values = _edge_values()[:200]
    for k in range(0, len(values) - 6, 3):
        f = make_frame(t=1_000_000 + 10_000 * k)
        f.truth.vel_W = np.array(values[k:k + 3]) / 100.0
        f.truth.accel_W = np.array(values[k + 3:k + 6]) / 100.0
        speed = values[k + 1] / 100.0
        ref = b"".join(pack(slow, m) for m in codec.encode_frame(f, speed, True, False))
        assert codec.encode_frame_bytes(fast, f, speed, True, False) == ref


def test_parse_hostport_takes_the_callers_default_host_or_requires_one():
    from autopilot.mavlink.framing import parse_hostport

    assert parse_hostport("10.0.0.2:4560", None) == ("10.0.0.2", 4560)
    assert parse_hostport("14550", "127.0.0.1") == ("127.0.0.1", 14550)
    assert parse_hostport(":14550", "127.0.0.1") == ("127.0.0.1", 14550)
    for text, default in (("localhost", None), (":4560", None), ("h:x", "127.0.0.1"), ("h:0", None),
                          ("h:65536", "127.0.0.1"), ("nohostport", "127.0.0.1")):
        with pytest.raises(ValueError):
            parse_hostport(text, default)
