"""Setpoint-gated lockstep: a scheduled offboard stream that is not ahead holds the step.

The shell (autopilot.loop) asks Vehicle.awaiting_setpoints before each step; these tests pin
down when that is true, so a script's flight is the same at any speed and machine load.
"""

from __future__ import annotations

from test_offboard import POS_ONLY, sp, start_offboard
from vehicle_sim import Stack


def test_a_scheduled_stream_that_covers_the_step_does_not_hold_it():
    s = Stack()
    start_offboard(s)
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms + 500, POS_ONLY, (1.0, 0.0, -2.0)))
    assert not s.v.awaiting_setpoints(s.plant.t + 10_000)


def test_a_scheduled_stream_that_fell_behind_holds_the_step_until_it_catches_up():
    s = Stack()
    start_offboard(s)
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms + 50, POS_ONLY, (1.0, 0.0, -2.0)))
    assert s.v.awaiting_setpoints(s.plant.t + 60_000)       # the schedule ends before this step
    s.send(sp(now_ms + 60, POS_ONLY, (1.0, 0.0, -2.0)))
    assert not s.v.awaiting_setpoints(s.plant.t + 60_000)   # covered again


def test_setpoints_applied_on_receipt_never_hold_the_step():
    s = Stack()
    start_offboard(s)                   # time_boot_ms 0: applied on receipt, not scheduled
    for _ in range(20):
        s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)))
        s.step()
    assert not s.v.awaiting_setpoints(s.plant.t + 10_000)


def test_a_scheduled_stream_holds_the_step_in_any_mode_disarmed_included():
    # a script streams from the ground so that its arming and mode changes, deferred to the
    # end of its schedule by the shell, happen on planned steps
    s = Stack()
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms + 50, POS_ONLY, (1.0, 0.0, -2.0)))
    assert not s.v.armed
    assert not s.v.awaiting_setpoints(s.plant.t + 50_000)
    assert s.v.awaiting_setpoints(s.plant.t + 60_000)


def test_without_a_scheduled_stream_nothing_is_held():
    s = Stack()
    assert not s.v.awaiting_setpoints(s.plant.t + 100_000)


def _pitch(t_ms: int):
    from pymavlink.dialects.v20 import common as M
    from test_offboard import SYSID

    return M.MAVLink_set_attitude_target_message(int(t_ms), SYSID, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0)


def test_a_scheduled_pitch_sent_after_its_position_still_holds_the_step_until_it_is_in():
    # a sender that schedules the pitch after the position of the same instant: the step must
    # not run with the position in and the pitch not yet read (it would apply a step late)
    s = Stack()
    start_offboard(s)
    t = s.plant.t // 1000 + 100
    s.send(_pitch(t - 20))
    s.send(sp(t - 20, POS_ONLY, (1.0, 0.0, -2.0)))
    s.send(sp(t, POS_ONLY, (1.0, 0.0, -2.0)))   # the position of t is in, its pitch not yet
    assert s.v.awaiting_setpoints(t * 1000)
    s.send(_pitch(t))
    assert not s.v.awaiting_setpoints(t * 1000)
    # pitch first (the documented order): never held by the pitch
    s.send(_pitch(t + 20))
    assert s.v.awaiting_setpoints((t + 20) * 1000)  # the position of t + 20 is not in yet
    s.send(sp(t + 20, POS_ONLY, (1.0, 0.0, -2.0)))
    assert not s.v.awaiting_setpoints((t + 20) * 1000)


def test_a_pitch_schedule_that_stopped_no_longer_holds_the_clock():
    s = Stack()
    start_offboard(s)
    t = s.plant.t // 1000 + 100
    s.send(_pitch(t))
    s.send(sp(t, POS_ONLY, (1.0, 0.0, -2.0)))
    for k in range(1, 40):  # positions only from here, 20 ms apart: 0.78 s past the last pitch
        s.send(sp(t + 20 * k, POS_ONLY, (1.0, 0.0, -2.0)))
    assert not s.v.awaiting_setpoints((t + 700) * 1000)
    assert s.v.offboard_scheduled_until_us == (t + 780) * 1000
    s.v.disarm(s.plant.t, force=True)  # a disarm ends both schedules
    assert s.v.offboard_scheduled_until_us is None


def test_a_landing_ends_the_schedule_and_a_new_stream_starts_a_new_one():
    # a script's flight ends with its land command at the end of its schedule: the clock must
    # not then be held for setpoints that will never come (it was, 3 s of wall per flight)
    from autopilot.commander.modes import FlightMode

    for mode in (FlightMode.LAND, FlightMode.RTL):
        s = Stack()
        start_offboard(s)
        now_ms = s.plant.t // 1000
        s.send(sp(now_ms + 50, POS_ONLY, (1.0, 0.0, -2.0)))
        assert s.v.awaiting_setpoints(s.plant.t + 60_000)
        assert s.v.set_flight_mode(mode) == 0                 # MAV_RESULT_ACCEPTED
        assert not s.v.awaiting_setpoints(s.plant.t + 60_000)
        s.send(sp(now_ms + 100, POS_ONLY, (1.0, 0.0, -2.0)))  # scheduled ahead again
        assert s.v.awaiting_setpoints(s.plant.t + 110_000)
