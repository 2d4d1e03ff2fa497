"""Time-tagged setpoints are bounded and per source (design.md §6.3).

A second peer's schedule stamped far ahead must neither reach into the future without bound
nor defer another ground station's commands; the commands that bring the vehicle down are
never deferred; the offboard stream belongs to the source that started it.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import development as dev
from test_offboard import CUSTOM, POS_ONLY, SYSID, sp, start_offboard
from vehicle_sim import GCS, Stack, wire

from autopilot.commander.modes import FlightMode
from autopilot.mavlink.schedule_gate import HOLD_BACKOFF_RESET_S, ScheduleGate, urgent

M = dev
HOSTILE = ("127.0.0.1", 40001)


def _texts(s: Stack) -> list[str]:
    return [m.text for m in s.drain() if m.get_type() == "STATUSTEXT"]


def test_a_setpoint_beyond_com_of_ahead_max_is_dropped_counted_and_reported_once():
    s = Stack()
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms, POS_ONLY, (0.0, 0.0, -1.0)), peer=HOSTILE)        # synchronised
    s.drain()
    for _ in range(3):
        s.send(sp(now_ms + 1_000_000_000, POS_ONLY, (0.0, 0.0, -1.0)), peer=HOSTILE)
    assert s.offboard.too_far_ahead == 3
    texts = _texts(s)
    assert len([t for t in texts if "too far ahead" in t]) == 1, texts
    assert s.v.offboard_scheduled_until_us is None   # nothing was scheduled
    assert len(s.v.navigator.offboard.queue) == 0


def test_the_bound_leaves_the_scripts_schedules_alone():
    # gcs_scripts.flight.plan schedules at most lead_s + start_grid_s + 1 s ahead (13 s with the
    # defaults, the first setpoint included); the default bound lies well beyond
    s = Stack()
    assert s.params["COM_OF_AHEAD_MAX"] >= 2 * 13.0
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms + 12_010, POS_ONLY, (0.0, 0.0, -1.0)))
    s.send(sp(now_ms + 13_010, POS_ONLY, (0.0, 0.0, -1.0)))
    assert s.v.offboard_scheduled_until_us == (now_ms + 13_010) * 1000
    assert s.offboard.too_far_ahead == 0


def test_a_sender_on_its_own_clock_still_applies_on_receipt():
    s = Stack()
    far = s.plant.t // 1000 + int(s.params["COM_OF_AHEAD_MAX"] * 1000) + 3_600_000  # MAVSDK-like
    s.send(sp(far, POS_ONLY, (0.0, 0.0, -1.0)))
    s.send(sp(far + 10, POS_ONLY, (0.0, 0.0, -1.0)))
    assert s.offboard.too_far_ahead == 0
    assert s.v.offboard_scheduled_until_us is None


def test_the_stream_belongs_to_its_source_until_it_times_out():
    s = Stack()
    start_offboard(s)                                      # the GCS owns the stream
    assert s.offboard.owner == (GCS, 255, 190)
    s.drain()
    for _ in range(3):
        s.send(sp(0, POS_ONLY, (5.0, 0.0, -2.0)), peer=HOSTILE)
    assert s.offboard.not_owner == 3
    assert len([t for t in _texts(s) if "refused" in t]) == 1
    s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)))              # the owner goes on
    assert s.offboard.owner == (GCS, 255, 190)
    # the same address with another sysid/compid is another source
    s.send(sp(0, POS_ONLY, (5.0, 0.0, -2.0)), src=(42, 190))
    assert s.offboard.not_owner == 4
    s.run(s.params["COM_OF_LOSS_T"] + 0.05)                # the owner fell silent
    s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)), peer=HOSTILE)
    assert s.offboard.owner == (HOSTILE, 255, 190)


def test_leaving_offboard_frees_the_stream():
    s = Stack()
    start_offboard(s)
    s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)))              # fed in OFFBOARD
    s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)), peer=HOSTILE)
    assert s.offboard.not_owner == 1
    assert s.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, 4, 3) == M.MAV_RESULT_ACCEPTED   # LOITER
    s.send(sp(0, POS_ONLY, (0.0, 0.0, -2.0)), peer=HOSTILE)
    assert s.offboard.owner == (HOSTILE, 255, 190)
    assert s.offboard.not_owner == 1                        # the refusal in OFFBOARD only


def _cmd(cmd, *params):
    p = list(params) + [0.0] * (7 - len(params))
    return wire(M.MAVLink_command_long_message(SYSID, 1, cmd, 0, *p))


def _gated_stack():
    """A Stack whose stream is scheduled 5 s ahead by HOSTILE, and its gate."""
    s = Stack()
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms + 5000, POS_ONLY, (0.0, 0.0, -1.0)), peer=HOSTILE)
    assert s.v.offboard_scheduled_until_us is not None
    return s, ScheduleGate(s.v, lambda: s.offboard.owner)


def test_one_sources_schedule_never_defers_another_sources_commands():
    s, gate = _gated_stack()
    arm = _cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert not gate.defer(arm, GCS, s.plant.t)             # the real GCS: executed at once
    assert gate.defer(arm, HOSTILE, s.plant.t)             # the scheduling source: deferred
    other_src = wire(M.MAVLink_command_long_message(SYSID, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                                    1, 0, 0, 0, 0, 0, 0), src=(42, 190))
    assert not gate.defer(other_src, HOSTILE, s.plant.t)   # same address, other sysid


URGENT = [
    _cmd(M.MAV_CMD_NAV_LAND),
    _cmd(M.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    _cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 0),
    _cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196),
    _cmd(M.MAV_CMD_DO_FLIGHTTERMINATION, 1),
    _cmd(M.MAV_CMD_DO_SET_MODE, CUSTOM, 4, 6),               # AUTO.LAND
    _cmd(M.MAV_CMD_DO_SET_MODE, CUSTOM, 4, 5),               # AUTO.RTL
    _cmd(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_LAND),
    _cmd(M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_STANDARD_MODE_SAFE_RECOVERY),
    wire(M.MAVLink_set_mode_message(SYSID, CUSTOM, (4 << 16) | (6 << 24))),
    wire(M.MAVLink_set_mode_message(SYSID, CUSTOM, (4 << 16) | (5 << 24))),
    wire(M.MAVLink_command_int_message(SYSID, 1, 0, M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0, 0)),
]


@pytest.mark.parametrize("msg", URGENT, ids=lambda m: f"{m.get_type()}")
def test_land_rtl_disarm_and_termination_are_never_deferred(msg):
    s, gate = _gated_stack()
    assert urgent(msg)
    assert not gate.defer(msg, HOSTILE, s.plant.t)         # not even the scheduling source's


@pytest.mark.parametrize("msg", [
    _cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1),
    _cmd(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), float("nan"), float("nan"), 2.0),
    _cmd(M.MAV_CMD_DO_SET_MODE, CUSTOM, 6, 0),               # OFFBOARD
    _cmd(M.MAV_CMD_DO_SET_MODE, CUSTOM, float("nan"), float("inf")),
    _cmd(M.MAV_CMD_DO_SET_STANDARD_MODE, float("nan")),
    wire(M.MAVLink_set_mode_message(SYSID, CUSTOM, 6 << 16)),
], ids=lambda m: m.get_type())
def test_the_scheduling_sources_other_commands_still_take_effect_at_the_end_of_its_schedule(msg):
    s, gate = _gated_stack()
    assert not urgent(msg)
    assert gate.defer(msg, HOSTILE, s.plant.t)


def test_a_land_from_the_real_gcs_is_executed_while_a_hostile_schedule_runs():
    s = Stack()
    start_offboard(s)
    s.run(1.0)
    s.drain()
    now_ms = s.plant.t // 1000
    s.send(sp(now_ms, POS_ONLY, (0.0, 0.0, -2.0)), peer=HOSTILE)
    s.send(sp(now_ms + 1_000_000_000, POS_ONLY, (0.0, 0.0, -2.0)), peer=HOSTILE)
    gate = ScheduleGate(s.v, lambda: s.offboard.owner)
    land = _cmd(M.MAV_CMD_NAV_LAND)
    assert not gate.defer(land, GCS, s.plant.t)
    assert s.command(M.MAV_CMD_NAV_LAND) == M.MAV_RESULT_ACCEPTED
    assert s.v.mode is FlightMode.LAND


def test_a_crowd_of_sources_does_not_grow_the_offboard_state_without_bound():
    s = Stack()
    now_ms = s.plant.t // 1000
    for i in range(2000):
        s.send(sp(now_ms, POS_ONLY, (0.0, 0.0, -1.0)), peer=("127.0.0.1", 30000 + i))
        s.send(sp(now_ms + 1_000_000_000, POS_ONLY, (0.0, 0.0, -1.0)), peer=("127.0.0.1", 30000 + i))
    assert len(s.offboard._own_clock) <= 256
    assert len(s.offboard._warned) <= 1025
    assert s.offboard.too_far_ahead == 2000


def test_holds_that_run_out_back_off_so_a_silent_owner_cannot_stop_the_clock_per_schedule_end():
    """Each hold that runs out halves the next one; the whole series is bounded by twice the
    full wait, and after HOLD_BACKOFF_RESET_S of wall time without one the full wait is back."""
    _, gate = _gated_stack()
    full = 3.0
    wall, total = 100.0, 0.0
    for _ in range(40):  # a hostile owner: schedule a little ahead, fall silent, again and again
        limit = gate.hold_limit_s(wall, full)
        total += limit
        wall += limit
        gate.give_up(wall)
    assert gate.hold_limit_s(wall, full) < 1e-6
    assert total <= 2 * full
    assert gate.hold_limit_s(wall + HOLD_BACKOFF_RESET_S + 0.1, full) == full
    _, fresh = _gated_stack()
    assert fresh.hold_limit_s(0.0, full) == full  # a script that stopped once gets the whole wait
