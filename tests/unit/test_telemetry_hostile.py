"""Outbound packing never raises (design.md §6.3): every telemetry message, from snapshots holding
hostile values (NaN, ±inf, 1e30, beyond float32, huge and negative times), packs on an unsigned and
on a signed link, and decodes back. Property-based (hypothesis)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from vehicle_sim import Stack

from autopilot.mavlink.fastpack import payload
from autopilot.mavlink.framing import new_parser
from autopilot.mavlink.gcs_link import GcsLink
from autopilot.mavlink.hil_codec import mavlink
from autopilot.mavlink.telemetry import (
    ControllerSummary,
    EstimatorSummary,
    SensorHealth,
    TelemetrySnapshot,
)
from autopilot.mavlink.wire_ints import INT16_MAX, UINT16_MAX
from autopilot.model.datatypes import ActuatorCommand, NavState, Reference, TruthState

HOSTILE = [math.nan, math.inf, -math.inf, 1e30, -1e30, 1e39, -1e300, 3.5e38, 0.0, -0.0, 5e-324]
floats = st.one_of(st.sampled_from(HOSTILE), st.floats(allow_nan=True, allow_infinity=True))
times = st.one_of(st.sampled_from([0, -1, -(2 ** 40), 2 ** 32, 2 ** 64 - 1, 2 ** 64, 2 ** 70]),
                  st.integers(min_value=-(2 ** 72), max_value=2 ** 72))
vec3 = st.lists(floats, min_size=3, max_size=3).map(np.array)
vec4 = st.lists(floats, min_size=4, max_size=4).map(np.array)
STREAMS = ("sys_status", "attitude", "attitude_quaternion", "local_position", "global_position",
           "home_position", "extended_sys_state", "position_target", "servo_output_raw",
           "actuator_output_status", "estimator_status", "named_values", "hil_state_quaternion")


@st.composite
def snapshots(draw):
    t = draw(times)
    nav = NavState(t, draw(vec3), draw(vec3), draw(vec4), tuple(draw(vec3).tolist()), draw(vec3), draw(vec3),
                   draw(vec3), draw(vec3))
    ref = Reference(draw(vec3), draw(vec3), draw(vec3), *[draw(floats) for _ in range(6)])
    est = EstimatorSummary(True, True, True, True, tuple(draw(vec3).tolist()), tuple(draw(vec3).tolist()),
                           tuple(draw(vec3).tolist()), *[draw(floats) for _ in range(4)])
    cmd = ActuatorCommand(draw(times), *[draw(floats) for _ in range(5)], True)
    ctrl = ControllerSummary(draw(floats), tuple(draw(floats) for _ in range(5)), draw(st.booleans()), cmd)
    truth = TruthState(draw(times), draw(vec3), draw(vec3), draw(vec4), draw(vec3), draw(vec3))
    return t, nav, ref, est, ctrl, truth


@pytest.fixture(scope="module")
def stack():
    s = Stack()
    s.out = s.step()
    return s


@pytest.fixture(scope="module")
def links():
    unsigned = GcsLink("u", ("127.0.0.1", 0), None, 1, 1)
    signed = GcsLink("s", ("127.0.0.1", 0), None, 1, 1, signing_key=b"k" * 32)
    yield unsigned, signed
    unsigned.close()
    signed.close()


def _decode(buf: bytes, signed: bool):
    rx = new_parser(2, 2)
    if signed:
        rx.signing.secret_key = b"k" * 32
    return rx.decode(bytearray(buf))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                               HealthCheck.function_scoped_fixture])
@given(snap=snapshots())
@example(snap=(10**6, *[None] * 5))  # a GLOBAL_POSITION_INT at +1e9 µs velocity (filled in below)
def test_every_telemetry_message_packs_from_a_hostile_snapshot(stack, links, snap):
    t, nav, ref, est, ctrl, truth = snap
    if nav is None:  # the example: row 4's blown-up velocity, 1e6 m/s
        big = np.array([1e6, -1e6, 1e6])
        nav = NavState(t, big, big, np.array([1.0, 0, 0, 0]), (0.0, 0.0, math.nan), big, big, big, big)
        ref, est, ctrl, truth = None, None, None, None
    vout = dataclasses.replace(stack.out, time_us=t, ref=ref)
    stack.telemetry.update(TelemetrySnapshot(t, nav, vout, est, ctrl, SensorHealth(), truth))
    for name in STREAMS:
        for msg in getattr(stack.telemetry, name)():
            for link in links:
                signed = link.encoder.signing.sign_outgoing
                back = _decode(link.encode(msg), signed)
                assert back is not None and back.get_msgId() == msg.get_msgId(), name
            payload(msg)


def test_global_position_int_clamps_velocity_and_marks_an_unknown_heading(stack):
    big = np.array([1e6, -1e6, -1e6])
    nav = NavState(0, np.array([1.0, 2.0, 3.0]), big, np.array([1.0, 0, 0, 0]), (0.0, 0.0, math.nan),
                   big, big, big, big)
    stack.telemetry.update(TelemetrySnapshot(0, nav, None))
    (msg,) = stack.telemetry.global_position()
    assert (msg.vx, msg.vy, msg.vz, msg.hdg) == (INT16_MAX, INT16_MAX, INT16_MAX, UINT16_MAX)
    assert _decode(_frame(msg), False).vx == INT16_MAX
    nan_nav = NavState(0, np.full(3, math.nan), np.full(3, math.nan), np.full(4, math.nan),
                       (math.nan,) * 3, big, big, big, big)
    stack.telemetry.update(TelemetrySnapshot(0, nan_nav, None))
    (msg,) = stack.telemetry.global_position()
    assert (msg.lat, msg.lon, msg.alt, msg.vx, msg.hdg) == (0, 0, 0, 0, UINT16_MAX)


def test_the_packer_net_clamps_any_message_that_does_not_fit():
    msg = mavlink.MAVLink_global_position_int_message(-5, 2 ** 40, math.nan, -(2 ** 40), 0, 10 ** 6,
                                                      -(10 ** 6), 7, 70000)
    back = _decode(_frame(msg), False)
    assert (back.time_boot_ms, back.lat, back.lon, back.alt, back.vx, back.vy, back.hdg) == (
        0, 2 ** 31 - 1, 0, -(2 ** 31), 32767, -32768, 65535)
    att = mavlink.MAVLink_attitude_message(0, 1e39, -1e39, math.nan, 1.0, 2.0, 3.0)
    back = _decode(_frame(att), False)
    assert back.roll == math.inf and back.pitch == -math.inf and math.isnan(back.yaw)


def _frame(msg) -> bytes:
    from autopilot.mavlink.fastpack import trimmed_payload
    from autopilot.mavlink.framing import frame

    return frame(trimmed_payload(msg), msg.get_msgId(), type(msg).crc_extra, 0, 1, 1)
