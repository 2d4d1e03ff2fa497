"""The offboard setpoint stream: on a fixed grid, ahead of the vehicle clock, segments back to back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.trajectory import make_trajectory
from gcs_scripts.flight import SetpointStream, hold_reference, setpoint_ned, transfer_reference


class FakeVehicle:
    def __init__(self):
        self.time_boot_ms = 1000
        self.pump_hooks = []
        self.sent = []

    def send_position_target(self, t_ms, pos, vel, acc, yaw, pitch):
        self.sent.append((t_ms, np.array(pos), np.array(vel), np.array(acc), yaw, pitch))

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
        pos, vel, acc, yaw, pitch = setpoint_ned(traj.reference(t_path))
        got = by_time[start_ms + int(round(t_path * 1000))]
        assert np.allclose(got[1], pos) and np.allclose(got[2], vel) and np.allclose(got[3], acc)
        assert got[4] == pytest.approx(yaw) and got[5] == pytest.approx(pitch)
    # past the end the stream holds the end pose at rest
    after = by_time[end_ms + 500]
    end_pos = setpoint_ned(traj.reference(10.0))[0]
    assert np.allclose(after[1], end_pos) and np.allclose(after[2], 0.0)


def test_setpoints_are_ned_and_mavlink_pitch():
    traj = make_trajectory("paper", (0.0, 0.0, 5.0))
    ref = traj.reference(5.0)
    pos, vel, acc, yaw, pitch = setpoint_ned(ref)
    assert pos[0] == pytest.approx(ref.pos_W[0]) and pos[1] == pytest.approx(-ref.pos_W[1])
    assert pos[2] == pytest.approx(-ref.pos_W[2]) and vel[2] == pytest.approx(-ref.vel_W[2])
    assert yaw == pytest.approx(-ref.psi) and pitch == pytest.approx(-ref.theta)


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
