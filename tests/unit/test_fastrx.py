"""The client's lazy telemetry receive path (gcs_scripts.client.receive): the same messages pymavlink
decodes, in datagram order, bad frames dropped, pymavlink's state kept."""

from __future__ import annotations

import os
import socket

os.environ.setdefault("MAVLINK20", "1")

import pytest  # noqa: E402
from pymavlink import mavutil  # noqa: E402

from gcs_scripts.client import vehicle as client  # noqa: E402
from gcs_scripts.client.receive import LAZY_TYPES, FastReceiver, LazyMessage  # noqa: E402

M = mavutil.mavlink


def _sender(seq0: int = 0) -> M.MAVLink:
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.seq = seq0
    return mav


def _pack(mav: M.MAVLink, msg, **kw) -> bytes:
    """``msg`` framed by ``mav``, its sequence number advanced as ``send`` does."""
    buf = msg.pack(mav, **kw)
    mav.seq = (mav.seq + 1) % 256
    return buf


def _telemetry(mav: M.MAVLink) -> list[bytes]:
    """One frame of each kind of the autopilot's streams, some with zero tails (trimmed)."""
    msgs = [
        M.MAVLink_attitude_message(123456, 0.1, -0.2, 3.0, 0.01, 0.0, 0.0),
        M.MAVLink_attitude_quaternion_message(123457, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, [0, 0, 0, 0]),
        M.MAVLink_local_position_ned_message(4294967295, 1.5, -2.5, -5.0, 0.1, 0.2, 0.3),
        M.MAVLink_global_position_int_message(7, 473977420, 85455940, 500000, 5000, 1, 2, 3, 9000),
        M.MAVLink_named_value_float_message(99, b"v_ad", 0.25),
        M.MAVLink_sys_status_message(1, 1, 1, 500, 0, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0),
        M.MAVLink_extended_sys_state_message(0, 2),
        M.MAVLink_estimator_status_message(5, 0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.0, 0.0),
        M.MAVLink_servo_output_raw_message(1000, 0, 1500, 1500, 1500, 1500, 1500, 0, 0, 0),
    ]
    return [_pack(mav, m) for m in msgs]


def _rx() -> tuple[FastReceiver, object]:
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=245, dialect="common")
    return FastReceiver(conn), conn


def test_lazy_messages_carry_the_fields_pymavlink_decodes_trimmed_payloads_included():
    rx, conn = _rx()
    try:
        frames = _telemetry(_sender())
        rx.parse(b"".join(frames))
        ref = type(conn.mav)(None)  # the connection's dialect
        assert len(rx.pending) == len(frames)
        for frame, got in zip(frames, rx.pending):
            want = ref.parse_buffer(frame)[0]
            assert isinstance(got, LazyMessage) and got.get_type() in LAZY_TYPES
            assert got.get_type() == want.get_type() and got.get_msgId() == want.get_msgId()
            assert (got.get_srcSystem(), got.get_srcComponent(), got.get_seq()) == (1, 1, want.get_seq())
            if "time_boot_ms" in want.fieldnames:
                assert got._msg is None and got.time_boot_ms == want.time_boot_ms  # read from the frame
            else:
                assert getattr(got, "time_boot_ms", None) is None
            assert got._msg is None  # nothing decoded yet
            assert got.to_dict() == want.to_dict() and str(got) == str(want) and got == want
        assert rx.bad_frames == 0 and conn.mav_loss == 0
    finally:
        conn.close()


def test_a_mixed_datagram_keeps_its_order_drops_a_bad_frame_and_posts_the_rest_through_pymavlink():
    rx, conn = _rx()
    try:
        mav = _sender(250)  # sequence numbers wrap inside the datagram
        hb = _pack(mav, M.MAVLink_heartbeat_message(M.MAV_TYPE_TRICOPTER, M.MAV_AUTOPILOT_GENERIC,
                                                    0, 0, 3, 3))
        att = _pack(mav, M.MAVLink_attitude_message(10, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        bad = bytearray(_pack(mav, M.MAVLink_attitude_message(20, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)))
        bad[12] ^= 0xFF  # corrupt the payload: the CRC no longer matches
        text = _pack(mav, M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"hello"))
        lpos = _pack(mav, M.MAVLink_local_position_ned_message(30, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0))
        rx.parse(hb + att + bytes(bad) + text + lpos)
        got = list(rx.pending)
        assert [m.get_type() for m in got] == ["HEARTBEAT", "ATTITUDE", "STATUSTEXT", "LOCAL_POSITION_NED"]
        assert not isinstance(got[0], LazyMessage) and not isinstance(got[2], LazyMessage)
        assert got[2].text == "hello" and got[1].time_boot_ms == 10 and got[3].x == 1.0
        assert rx.bad_frames == 1
        assert "HEARTBEAT" in conn.messages  # pymavlink's own bookkeeping for what it decoded
        assert conn.mav_loss == 1  # the dropped frame's sequence number, nothing else
    finally:
        conn.close()


def test_mavlink1_and_a_frame_cut_short_go_to_pymavlink_which_copes():
    rx, conn = _rx()
    try:
        v1 = M.MAVLink(None, srcSystem=1, srcComponent=1)
        old = M.MAVLink_attitude_message(40, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0).pack(v1, force_mavlink1=True)
        cut = M.MAVLink_attitude_message(50, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(_sender())[:-5]
        rx.parse(old + cut)
        assert [m.get_type() for m in rx.pending] == ["ATTITUDE"] and rx.pending[0].roll == 0.5
    finally:
        conn.close()


def test_the_vehicle_pumps_lazy_telemetry_over_udp_and_keeps_its_clock():
    conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=245, dialect="common")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        v = client.Vehicle(conn, progress=None)
        assert v._rx is not None
        v.target_system, v.target_component = 1, 1
        v.send_heartbeats = False
        frames = _telemetry(_sender())
        tx.sendto(b"".join(frames), conn.port.getsockname())
        seen = [v.pump(timeout_s=1.0) for _ in frames]
        assert [m.get_type() for m in seen] == [
            "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
            "NAMED_VALUE_FLOAT", "SYS_STATUS", "EXTENDED_SYS_STATE", "ESTIMATOR_STATUS", "SERVO_OUTPUT_RAW"]
        assert v.time_boot_ms == 99  # NAMED_VALUE_FLOAT's, the last with a time_boot_ms
        assert v.messages["LOCAL_POSITION_NED"].z == pytest.approx(-5.0)
        assert not v.backlog()
    finally:
        tx.close()
        conn.close()
