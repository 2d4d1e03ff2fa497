"""Offboard setpoints: type_mask, NED -> W, scheduling ahead by time_boot_ms, pitch, stream loss."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import SYSID, Stack

from autopilot.commander.modes import FlightMode
from autopilot.model.frames import quat_from_euler, quat_ned_from_w

M = dev
POS_ONLY = 0b110111111000  # use x, y, z; ignore velocity, acceleration, yaw, yaw rate
POS_YAW = 0b100111111000
VEL_ONLY = 0b110111000111
CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def sp(t_ms, mask, pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0,
       frame=M.MAV_FRAME_LOCAL_NED):
    return M.MAVLink_set_position_target_local_ned_message(int(t_ms), SYSID, 1, frame, mask, *pos, *vel, *acc,
                                                           yaw, yaw_rate)


def start_offboard(s: Stack, pos_ned=(0.0, 0.0, -2.0), mask=POS_ONLY):
    """Arm on the ground, stream a setpoint, switch to OFFBOARD (the PX4 sequence)."""
    s.send(sp(0, mask, pos_ned))
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0) == M.MAV_RESULT_ACCEPTED
    assert s.v.mode is FlightMode.OFFBOARD


def stream(s: Stack, seconds: float, mask=POS_ONLY, pos_ned=(0.0, 0.0, -2.0)):
    for _ in range(int(seconds * 100)):
        s.send(sp(0, mask, pos_ned))
        s.step()


def test_offboard_entry_requires_a_setpoint_stream():
    s = Stack()
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    s.send(sp(0, POS_ONLY, (0, 0, -1)))
    s.run(s.params["COM_OF_LOSS_T"] + 0.1)  # the stream went stale
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    s.send(sp(0, POS_ONLY, (0, 0, -1)))
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0) == M.MAV_RESULT_ACCEPTED


def test_position_setpoint_is_converted_from_ned_to_w():
    s = Stack()
    start_offboard(s)
    stream(s, 0.2, POS_YAW, (1.0, 2.0, -3.0))
    s.send(sp(0, POS_YAW, (1.0, 2.0, -3.0), yaw=0.5))
    out = s.step()
    np.testing.assert_allclose(out.ref.pos_W, [1.0, -2.0, 3.0])
    assert math.isclose(out.ref.psi, -0.5, abs_tol=1e-6)
    np.testing.assert_allclose(out.ref.vel_W, 0.0)  # not given: zero feed-forward


def test_feedforward_fields_are_used_when_given():
    s = Stack()
    start_offboard(s)
    s.send(sp(0, 0b000000000000, (1.0, 2.0, -3.0), (0.1, 0.2, -0.3), (0.01, 0.02, -0.03), 0.2, 0.4))
    r = s.step().ref
    np.testing.assert_allclose(r.vel_W, [0.1, -0.2, 0.3], rtol=1e-6)
    np.testing.assert_allclose(r.acc_W, [0.01, -0.02, 0.03], rtol=1e-6)
    assert math.isclose(r.psi, -0.2, abs_tol=1e-6) and math.isclose(r.psi_dot, -0.4, abs_tol=1e-6)


def test_type_mask_velocity_only_integrates_the_position_reference():
    s = Stack()
    start_offboard(s, (0.0, 0.0, -2.0))
    stream(s, 1.0)
    for _ in range(100):
        s.send(sp(0, VEL_ONLY, vel=(0.5, 0.0, 0.0)))
        out = s.step()
    assert abs(out.ref.pos_W[0] - 0.5) < 0.02 and abs(out.ref.pos_W[2] - 2.0) < 1e-9
    np.testing.assert_allclose(out.ref.vel_W, [0.5, 0.0, 0.0])


def test_type_mask_ignored_axis_holds_its_reference():
    s = Stack()
    start_offboard(s, (0.0, 0.0, -2.0))
    stream(s, 0.5)
    s.send(sp(0, POS_ONLY | 0b100, (3.0, 0.0, -9.0)))  # z ignored
    r = s.step().ref
    assert r.pos_W[0] == 3.0 and r.pos_W[2] == 2.0


def test_force_set_bit_ignores_accelerations():
    s = Stack()
    start_offboard(s)
    s.send(sp(0, M.POSITION_TARGET_TYPEMASK_FORCE_SET, (0, 0, -2), acc=(5.0, 5.0, 5.0)))
    np.testing.assert_allclose(s.step().ref.acc_W, 0.0)


def test_setpoint_ahead_of_clock_is_applied_at_its_time():
    s = Stack()
    start_offboard(s)
    t_ms = s.plant.t // 1000 + 2000
    s.send(sp(t_ms, POS_ONLY, (4.0, 0.0, -2.0)))
    while s.plant.t < (t_ms - 10) * 1000:
        s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)))
        assert s.step().ref.pos_W[0] == 0.0
    s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)))
    s.step()  # still 10 ms early
    out = s.step()  # the vehicle clock reaches t_ms
    assert out.time_us == t_ms * 1000 and out.ref.pos_W[0] == 4.0


def test_scheduled_path_flies_identically_whatever_the_delivery():
    path = [(int(t), (math.sin(t / 500.0), 0.0, -2.0)) for t in range(3000, 8000, 20)]

    def fly(upfront: bool):
        s = Stack()
        start_offboard(s)
        if upfront:
            for t, p in path:
                s.send(sp(t, POS_ONLY, p))
        refs = []
        i = 0
        while s.plant.t < 9_000_000:
            now_ms = s.plant.t // 1000
            while not upfront and i < len(path) and path[i][0] <= now_ms + 500:  # streamed 0.5 s ahead
                s.send(sp(path[i][0], POS_ONLY, path[i][1]))
                i += 1
            if s.plant.t < 3_000_000:
                s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)))
            out = s.step()
            refs.append((out.time_us, *out.ref.pos_W))
        return np.array(refs)

    a, b = fly(True), fly(False)
    np.testing.assert_array_equal(a, b)
    assert np.ptp(a[:, 1]) > 1.5


def test_sender_with_an_unrelated_clock_is_applied_on_receipt():
    s = Stack()
    far = s.plant.t // 1000 + int(s.params["COM_OF_AHEAD_MAX"] * 1000) + 3_600_000  # MAVSDK-like
    s.send(sp(far, POS_ONLY, (0.0, 0.0, -2.0)), src=(245, 190))
    assert any(m.get_type() == "STATUSTEXT" and "unsynced" in m.text for m in s.drain())
    assert s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, src=(245, 190)) == M.MAV_RESULT_ACCEPTED
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0, src=(245, 190)) == M.MAV_RESULT_ACCEPTED
    s.send(sp(far + 10, POS_ONLY, (2.0, 0.0, -2.0)), src=(245, 190))
    assert s.step().ref.pos_W[0] == 2.0


def test_other_frames_are_refused():
    s = Stack()
    start_offboard(s)
    s.send(sp(0, POS_ONLY, (9.0, 9.0, -9.0), frame=M.MAV_FRAME_BODY_NED))
    assert s.step().ref.pos_W[0] == 0.0


def test_attitude_target_pitch_sets_theta_and_ignores_roll():
    s = Stack()
    start_offboard(s)
    q = quat_ned_from_w(quat_from_euler(0.4, 0.3, 0.2))  # roll 0.4, theta 0.3, psi 0.2 (paper frames)
    mask = M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE | M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    q = list(map(float, q))
    s.send(M.MAVLink_set_attitude_target_message(0, SYSID, 1, mask, q, 0.0, -0.05, 0.0, 0.5))
    r = s.step().ref
    assert math.isclose(r.theta, 0.3, abs_tol=1e-6)
    assert math.isclose(r.theta_dot, 0.05, abs_tol=1e-6)
    assert math.isclose(r.psi, 0.0, abs_tol=1e-9)  # heading comes from the position target only
    ignore = M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
    s.send(M.MAVLink_set_attitude_target_message(0, SYSID, 1, ignore, [1.0, 0, 0, 0], 0, 0, 0, 0))
    assert math.isclose(s.step().ref.theta, 0.3, abs_tol=1e-6)


def test_pitch_returns_to_level_after_leaving_offboard():
    s = Stack()
    start_offboard(s)
    q = quat_ned_from_w(quat_from_euler(0.0, 0.3, 0.0))
    s.send(M.MAVLink_set_attitude_target_message(0, SYSID, 1, 0b111, list(map(float, q)), 0, 0, 0, 0))
    stream(s, 3.0)
    assert math.isclose(s.plant.outputs[-1].ref.theta, 0.3, abs_tol=1e-6)
    s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 4, 3)
    s.run(5.0)
    ths = [o.ref.theta for o in s.plant.outputs[-500:]]
    assert abs(ths[-1]) < 1e-3 and max(np.abs(np.diff(ths))) <= s.params["MPC_PITR_MAX"] * 0.01 + 1e-9


def test_offboard_loss_triggers_hold_after_timeout():
    s = Stack()
    start_offboard(s)
    stream(s, 3.0)
    s.run(s.params["COM_OF_LOSS_T"] - 0.05)
    assert s.v.mode is FlightMode.OFFBOARD
    s.run(0.1)
    assert s.v.mode is FlightMode.LOITER and s.v.intended_mode is FlightMode.OFFBOARD
    texts = [m.text for m in s.drain() if m.get_type() == "STATUSTEXT"]
    assert any("Offboard setpoints lost" in t for t in texts)


def test_queued_setpoints_keep_the_stream_alive():
    s = Stack()
    start_offboard(s)
    t0 = s.plant.t // 1000
    for k in range(1, 300):
        s.send(sp(t0 + 20 * k, POS_ONLY, (0.0, 0.0, -2.0)))
    s.run(5.0)
    assert s.v.mode is FlightMode.OFFBOARD
    s.run(2.0)  # queue ran out 6 s after t0
    assert s.v.mode is FlightMode.LOITER


def test_full_queue_drops_setpoints():
    s = Stack(COM_OF_QUEUE_MAX=3)
    start_offboard(s)
    t0 = s.plant.t // 1000
    for k in range(1, 6):
        s.send(sp(t0 + 1000 * k, POS_ONLY, (float(k), 0.0, -2.0)))
    texts = [str(e) for e in s.step().events]
    assert texts.count("Offboard queue full, setpoint dropped") == 2


def test_leaving_offboard_in_flight_continues_from_the_offboard_reference():
    s = Stack()
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
    s.run(8.0)
    assert s.v.mode is FlightMode.LOITER
    s.send(sp(0, POS_ONLY, (3.0, 0.0, -2.0)))
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0) == M.MAV_RESULT_ACCEPTED
    stream(s, 2.0, POS_ONLY, (3.0, 0.0, -2.0))
    before = s.plant.outputs[-1].ref
    s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 4, 3)
    after = s.step().ref
    assert np.linalg.norm(after.pos_W - before.pos_W) < 1e-3  # no jump back to the old hold point
    s.run(5.0)
    np.testing.assert_allclose(s.plant.pos, [3.0, 0.0, 2.0], atol=1e-3)
