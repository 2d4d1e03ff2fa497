"""Hostile command fields: every COMMAND_LONG / COMMAND_INT gets exactly one ACK and breaks nothing.

design.md §6.2 (hostile input): a field a peer controls is checked at the message boundary
before any conversion. Property-based (hypothesis): any float a MAVLink float field can carry
(NaN, ±inf, ±1e30, subnormals, the int32 limits) in any parameter of any command the vehicle
handles, over the wire (packed and parsed as a ground station's datagram would be), must

* never raise out of the service;
* be answered with exactly one COMMAND_ACK (or, for a REQUEST_MESSAGE, the ACK and then the
  messages), every one of which packs;
* leave the vehicle's state finite: its position target and takeoff altitude, the streams'
  intervals (which MESSAGE_INTERVAL reports as int32).
"""

from __future__ import annotations

import copy
import functools
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import SYSID, Stack, wire

M = dev
HANDLED = (
    M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND, M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_DO_SET_STANDARD_MODE, M.MAV_CMD_SET_MESSAGE_INTERVAL,
    M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_MISSION_START, M.MAV_CMD_REQUEST_MESSAGE,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, M.MAV_CMD_GET_HOME_POSITION,
)
#: Values that broke stacks before: non-finite, huge, the edges of the integer targets.
EDGES = [math.nan, math.inf, -math.inf, 1e30, -1e30, 3.4e38, -3.4e38, 2.0**31, -2.0**31 - 1, 2.0**24, -1.0,
         0.0, -0.0, 1.0, 0.5, 1e-45, 21196.0, 435.0, 30.0, 32.0, 245.0, 511.0, 512.0]


def _f32(x: float) -> float:
    """``x`` as the float32 the wire carries (out-of-range values become ±inf, as a C sender's)."""
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        return math.copysign(math.inf, x)


floats32 = st.one_of(st.sampled_from(EDGES), st.floats(width=32, allow_nan=True, allow_infinity=True))
params7 = st.lists(floats32, min_size=7, max_size=7)
int32s = st.one_of(st.sampled_from([0, 1, -1, 2**31 - 1, -2**31, 900_000_000, -1_800_000_000]),
                   st.integers(-2**31, 2**31 - 1))

_SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@functools.cache
def _template(flying: bool) -> Stack:
    s = Stack()
    if flying:
        s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
        s.run(0.5)
        s.drain()
    return s


def _stack(flying: bool) -> Stack:
    """A fresh copy of a vehicle on the ground or hovering after a takeoff (each example its own)."""
    return copy.deepcopy(_template(flying))


def _check_answer(s: Stack, cmd: int) -> None:
    out = s.drain()
    acks = [m for m in out if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1 and acks[0].command == cmd, out
    for m in out:
        wire(m)  # every answer packs
    nav = s.v.navigator
    assert nav._target is None or np.all(np.isfinite(nav._target))
    alt = getattr(nav, "takeoff_alt", None)
    assert alt is None or math.isfinite(alt)
    for msg_id in list(s.registry._streams):
        iv = s.registry.interval_us(msg_id)
        assert -1 <= iv <= 2**31 - 1


@pytest.mark.parametrize("cmd", HANDLED + (31999,))
@_SETTINGS
@given(p=params7, flying=st.booleans())
@example(p=[30.0, math.inf, 0, 0, 0, 0, 0], flying=True)   # SET_MESSAGE_INTERVAL to infinity
@example(p=[435.0, math.inf, 0, 0, 0, 0, 0], flying=False)  # AVAILABLE_MODES index infinity
@example(p=[1.0, 21196.0, 0, 0, 0, 0, 0], flying=True)      # a forced disarm in the air (accepted)
@example(p=[-1, 0, 0, math.nan, math.inf, 1e30, math.nan], flying=True)
def test_any_command_long_gets_one_ack_and_leaves_the_state_finite(cmd, p, flying):
    s = _stack(flying)
    s.send(M.MAVLink_command_long_message(SYSID, 1, cmd, 0, *[_f32(x) for x in p]))
    _check_answer(s, cmd)
    s.run(0.1)  # the vehicle steps on with whatever was accepted
    s.drain()


@pytest.mark.parametrize("cmd", HANDLED)
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(p=params7, x=int32s, y=int32s,
       frame=st.sampled_from([M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                              M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_LOCAL_NED, 200]))
def test_any_command_int_gets_one_ack_and_leaves_the_state_finite(cmd, p, x, y, frame):
    s = _stack(True)
    q = [_f32(v) for v in p]
    s.send(M.MAVLink_command_int_message(SYSID, 1, frame, cmd, 0, 0, q[0], q[1], q[2], q[3], x, y, q[6]))
    _check_answer(s, cmd)
    s.run(0.1)
    s.drain()


def test_set_message_interval_with_an_infinite_interval_is_denied_and_changes_nothing():
    s = Stack()
    for msg_id in (30, 32, 245):
        before = s.registry.interval_us(msg_id)
        for bad in (math.inf, -math.inf, math.nan, 1e30, -2.0):
            assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, bad) == M.MAV_RESULT_DENIED
            assert s.registry.interval_us(msg_id) == before
    for bad_id in (math.inf, 30.5, -1.0, 1e30):
        assert s.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, bad_id, 1e5) == M.MAV_RESULT_DENIED


def test_request_message_with_non_finite_or_fractional_parameters_is_denied():
    s = Stack()
    for idx in (math.inf, -math.inf, math.nan, 1.5, -1.0, 1e30):
        assert s.command(M.MAV_CMD_REQUEST_MESSAGE, 435, idx) == M.MAV_RESULT_DENIED
        assert [m for m in s.last if m.get_type() == "AVAILABLE_MODES"] == []
    for msg_id in (math.inf, 1e30, 435.5, -435.0):
        assert s.command(M.MAV_CMD_REQUEST_MESSAGE, msg_id) == M.MAV_RESULT_DENIED
    assert s.command(M.MAV_CMD_REQUEST_MESSAGE, 435, 1) == M.MAV_RESULT_ACCEPTED


def test_a_takeoff_or_reposition_to_infinity_is_denied():
    s = Stack()
    for alt in (math.inf, -math.inf, 1e30, 1e4):
        assert s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, alt) == \
            M.MAV_RESULT_DENIED
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    ok = s.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, 2.0)
    assert ok == M.MAV_RESULT_ACCEPTED
    s.run(3.0)
    for lat, lon, alt in ((math.inf, 0.0, math.nan), (math.nan, 1e30, math.nan), (91.0, 0.0, math.nan),
                          (math.nan, math.nan, math.inf), (math.nan, math.nan, 1e30)):
        assert s.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, lon, alt) == M.MAV_RESULT_DENIED
