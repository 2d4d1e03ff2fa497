"""The offboard setpoint stream: on a fixed grid, ahead of the vehicle clock, segments back to back."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest

from autopilot.navigation.trajectory import make_trajectory
from gcs_scripts.flight.setpoints import SetpointStream, hold_reference, setpoint_ned, transfer_reference


class FakeVehicle:
    def __init__(self):
        self.time_boot_ms = 1000
        self.pump_hooks = []
        self.sent = []
        self.bursts = []  # len(self.sent) at the end of each batched block

    @contextlib.contextmanager
    def batched(self):
        yield
        self.bursts.append(len(self.sent))

    def send_position_target(self, t_ms, pos, vel, acc, yaw, *, yaw_rate_rad_s, pitch_rad, pitch_rate_rad_s):
        self.sent.append(
            (
                t_ms,
                np.array(pos),
                np.array(vel),
                np.array(acc),
                yaw,
                pitch_rad,
                yaw_rate_rad_s,
                pitch_rate_rad_s,
            )
        )

    def advance(self, ms):
        self.time_boot_ms += ms
        for h in self.pump_hooks:
            h()


def test_setpoints_go_out_ahead_of_the_vehicle_clock_on_a_fixed_grid():
    v = FakeVehicle()
    s = SetpointStream(v, 1020, hold_reference([0, 0, 5]), lead_s=0.5, rate_hz=100, send_pitch=True)
    v.advance(0)
    times = [x[0] for x in v.sent]
    assert times[0] == 1020 and times[-1] <= 1000 + 500 and times[-1] > 1000 + 490
    assert np.all(np.diff(times) == 10)
    v.advance(1000)
    times = [x[0] for x in v.sent]
    assert np.all(np.diff(times) == 10) and times[-1] > 2000 + 490
    s.close()
    v.advance(1000)
    assert [x[0] for x in v.sent] == times  # closed: nothing more


def test_with_a_refill_the_stream_is_topped_up_in_bursts_and_never_runs_below_lead_minus_refill():
    v = FakeVehicle()
    s = SetpointStream(v, 1020, hold_reference([0, 0, 5]), lead_s=0.5, rate_hz=100, send_pitch=True,
                       refill_s=0.1)
    v.advance(0)
    assert v.bursts == [len(v.sent)] and v.sent[-1][0] == 1500
    for _ in range(300):  # 3 s of 10 ms steps
        v.advance(10)
        assert v.sent[-1][0] >= v.time_boot_ms + 400  # lead - refill ahead, always
    times = [x[0] for x in v.sent]
    assert np.all(np.diff(times) == 10)  # the same grid as unbatched, nothing twice
    sizes = np.diff([0, *v.bursts])
    assert len(v.bursts) <= 32 and sizes[1:].min() >= 10  # ~every 100 ms, >= 10 setpoints each
    s.hold_at(v.time_boot_ms + 10 + 500)  # a hold within reach is filled at once, whatever the refill
    assert v.sent[-1][0] < s.holds[0]
    v.advance(10)
    assert v.sent[-1][0] == s.holds[0]
    with pytest.raises(ValueError):
        SetpointStream(v, 1020, hold_reference([0, 0, 5]), lead_s=0.5, rate_hz=100, send_pitch=True,
                       refill_s=0.6)


def test_an_appended_segment_starts_right_after_what_was_sent_and_is_exact():
    v = FakeVehicle()
    s = SetpointStream(v, 1000, hold_reference([0, 0, 5]), lead_s=1.0, rate_hz=100, send_pitch=True)
    v.advance(0)
    traj = make_trajectory("paper", (0.0, 0.0, 5.0))
    start_ms, end_ms = s.append(traj.reference, 10.0)
    assert start_ms == v.sent[-1][0] + 10
    assert end_ms == start_ms + 10_000
    for _ in range(120):
        v.advance(100)
    by_time = {x[0]: x for x in v.sent}
    assert len(by_time) == len(v.sent)  # no time sent twice
    for t_path in (0.0, 3.3, 10.0):
        sp = setpoint_ned(traj.reference(t_path))
        got = by_time[start_ms + int(round(t_path * 1000))]
        assert np.allclose(got[1], sp.pos) and np.allclose(got[2], sp.vel) and np.allclose(got[3], sp.acc)
        assert got[4] == pytest.approx(sp.yaw) and got[5] == pytest.approx(sp.pitch)
        assert got[6] == pytest.approx(sp.yaw_rate) and got[7] == pytest.approx(sp.pitch_rate)
    # past the end the stream holds the end pose at rest
    after = by_time[end_ms + 500]
    end_pos = setpoint_ned(traj.reference(10.0)).pos
    assert np.allclose(after[1], end_pos) and np.allclose(after[2], 0.0)


def test_setpoints_are_ned_and_mavlink_pitch():
    traj = make_trajectory("paper", (0.0, 0.0, 5.0))
    ref = traj.reference(5.0)
    sp = setpoint_ned(ref)
    assert sp.pos[0] == pytest.approx(ref.pos_W[0]) and sp.pos[1] == pytest.approx(-ref.pos_W[1])
    assert sp.pos[2] == pytest.approx(-ref.pos_W[2]) and sp.vel[2] == pytest.approx(-ref.vel_W[2])
    assert sp.yaw == pytest.approx(-ref.psi) and sp.pitch == pytest.approx(-ref.theta)
    assert sp.yaw_rate == pytest.approx(-ref.psi_dot) and sp.pitch_rate == pytest.approx(-ref.theta_dot)


def test_the_transfer_arrives_at_rest_at_the_start():
    start = make_trajectory("paper", (0.0, 0.0, 5.0)).reference(0.0)
    f = transfer_reference([1.0, -1.0, 5.0], 0.2, start, 8.0)
    assert np.allclose(f(0.0).pos_W, [1.0, -1.0, 5.0])
    end = f(8.0)
    assert np.allclose(end.pos_W, start.pos_W) and np.allclose(end.vel_W, 0) and np.allclose(end.acc_W, 0)
    assert end.psi == pytest.approx(start.psi) and end.theta == pytest.approx(start.theta)
    mid_fd = (f(4.001).pos_W - f(3.999).pos_W) / 0.002
    assert np.allclose(mid_fd, f(4.0).vel_W, atol=1e-5)
    assert math.isfinite(f(100.0).psi)


def test_what_the_client_sends_decodes_on_the_autopilot_side_to_the_reference():
    """Client encoding -> wire -> autopilot.mavlink.offboard decoding: the paper-frame reference back."""
    from pymavlink.dialects.v20 import common as M

    from autopilot.mavlink.offboard import pitch_setpoint_from_msg, position_setpoint_from_msg
    from gcs_scripts.client.vehicle import Vehicle

    class Capture:
        def __init__(self):
            self.buf = bytearray()

        def write(self, b):
            self.buf += b

    cap = Capture()

    class Conn:
        mav = M.MAVLink(cap, srcSystem=245, srcComponent=190)

    v = Vehicle(Conn(), progress=None)
    v.target_system, v.target_component = 1, 1
    ref = make_trajectory("paper", (0.0, 0.0, 5.0)).reference(37.0)
    sp = setpoint_ned(ref)
    v.send_position_target(
        123_456,
        sp.pos,
        sp.vel,
        sp.acc,
        sp.yaw,
        yaw_rate_rad_s=sp.yaw_rate,
        pitch_rad=sp.pitch,
        pitch_rate_rad_s=sp.pitch_rate,
    )
    msgs = M.MAVLink(None).parse_buffer(bytes(cap.buf))
    pos_msg = next(m for m in msgs if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED")
    att_msg = next(m for m in msgs if m.get_type() == "SET_ATTITUDE_TARGET")
    assert pos_msg.time_boot_ms == att_msg.time_boot_ms == 123_456
    # the pitch goes first: the position setpoint is what tells the autopilot's schedule gate that
    # the grid point is in, so the pitch of that point must already be there (determinism)
    assert [m.get_type() for m in msgs] == ["SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED"]
    p = position_setpoint_from_msg(pos_msg, 0)
    th = pitch_setpoint_from_msg(att_msg, 0)
    assert np.allclose(p.pos_W, ref.pos_W, atol=1e-5) and np.allclose(p.vel_W, ref.vel_W, atol=1e-6)
    assert np.allclose(p.acc_W, ref.acc_W, atol=1e-6)
    assert p.psi == pytest.approx(ref.psi, abs=1e-6) and p.psi_dot == pytest.approx(ref.psi_dot, abs=1e-7)
    assert th.theta == pytest.approx(ref.theta, abs=1e-6) and th.theta_dot == pytest.approx(
        ref.theta_dot, abs=1e-7
    )
