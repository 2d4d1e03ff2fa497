"""The autopilot's cheaper per-step paths give exactly what the code they replace gave (the
speed work): offboard setpoint conversion, the stream registry's early return."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.messages import MessageRegistry
from autopilot.mavlink.offboard import pitch_setpoint_from_msg, position_setpoint_from_msg
from autopilot.mavlink.service import Outbox
from autopilot.model.frames import euler_from_quat, w_from_ned
from autopilot.navigation.setpoints import OffboardSetpoint, PitchSetpoint

M = mavlink


# --- the conversions as they were written before the fast path (the reference) ----------------

def _ref_masked(values, mask, first_bit):
    out = np.array(values, dtype=float)
    for i in range(3):
        if mask & (1 << (first_bit + i)):
            out[i] = math.nan
    return out


def _ref_position(msg, time_us):
    m = int(msg.type_mask)
    pos = _ref_masked((msg.x, msg.y, msg.z), m, 0)
    vel = _ref_masked((msg.vx, msg.vy, msg.vz), m, 3)
    acc = _ref_masked((msg.afx, msg.afy, msg.afz), m | (0b111 << 6 if m & M.POSITION_TARGET_TYPEMASK_FORCE_SET
                                                         else 0), 6)
    yaw = math.nan if m & M.POSITION_TARGET_TYPEMASK_YAW_IGNORE else float(msg.yaw)
    yaw_rate = math.nan if m & M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE else float(msg.yaw_rate)
    return OffboardSetpoint(time_us=time_us, pos_W=w_from_ned(pos), vel_W=w_from_ned(vel),
                            acc_W=w_from_ned(acc), psi=-yaw, psi_dot=-yaw_rate)


def _ref_pitch(msg, time_us):
    m = int(msg.type_mask)
    if m & M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        return None
    q = np.array(msg.q, dtype=float)
    n = float(np.linalg.norm(q))
    if not np.isfinite(q).all() or n == 0.0:
        return None
    _, pitch_frd, _ = euler_from_quat(q / n)
    rate = math.nan if m & M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE else -float(msg.body_pitch_rate)
    return PitchSetpoint(time_us=time_us, theta=-pitch_frd, theta_dot=rate)


def _bits(x) -> bytes:
    return np.asarray(x, dtype=float).tobytes()


def _wire(msg):
    """The message as a receiver decodes it (float32 fields)."""
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    return M.MAVLink(None).parse_char(msg.pack(mav))


def test_position_setpoint_conversion_is_bit_identical_to_the_reference():
    rng = np.random.default_rng(11)
    for k in range(3000):
        v = rng.normal(scale=[1e-3, 1.0, 1e3][k % 3], size=11).tolist()
        if k % 7 == 0:
            v[k % 11] = math.nan
        mask = int(rng.integers(0, 1 << 12))
        msg = M.MAVLink_set_position_target_local_ned_message(k, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, *v)
        if k % 2:
            msg = _wire(msg)
        a, b = position_setpoint_from_msg(msg, 7 * k), _ref_position(msg, 7 * k)
        assert a.time_us == b.time_us
        for f in ("pos_W", "vel_W", "acc_W", "psi", "psi_dot"):
            assert _bits(getattr(a, f)) == _bits(getattr(b, f)), (k, f)
    ints = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11)
    a, b = position_setpoint_from_msg(ints, 0), _ref_position(ints, 0)
    assert _bits(a.pos_W) == _bits(b.pos_W) and a.pos_W.dtype == b.pos_W.dtype


@pytest.mark.parametrize("special", [None, "nan", "inf", "zero", "huge", "ints"])
def test_pitch_setpoint_conversion_is_bit_identical_to_the_reference(special):
    rng = np.random.default_rng(12)
    for k in range(1500):
        q = rng.normal(size=4).tolist()
        if special == "nan":
            q[k % 4] = math.nan
        elif special == "inf":
            q[k % 4] = -math.inf
        elif special == "zero":
            q = [0.0, 0.0, 0.0, 0.0]
        elif special == "huge":
            q = [c * 1e200 for c in q]
        elif special == "ints":
            q = [int(c * 10) for c in q]
        mask = int(rng.integers(0, 256))
        msg = M.MAVLink_set_attitude_target_message(k, 1, 1, mask, q, 0.1, float(rng.normal()), 0.3, 0.5)
        if k % 2 and special not in ("huge", "ints"):
            msg = _wire(msg)
        a, b = pitch_setpoint_from_msg(msg, k), _ref_pitch(msg, k)
        if b is None:
            assert a is None
            continue
        assert a.time_us == b.time_us
        assert (_bits(a.theta), _bits(a.theta_dot)) == (_bits(b.theta), _bits(b.theta_dot))


def test_registry_early_return_emits_exactly_what_the_full_tick_emits():
    def build(cache: bool):
        out = Outbox()
        reg = MessageRegistry(out)
        hz = {"a": 20.0, "b": 3.0, "c": 0.0}
        for sid, name in ((1, "a"), (2, "b"), (3, "c")):
            reg.register_stream(sid, lambda now, sid=sid: [(sid, now)], lambda name=name: hz[name])
        reg.register_stream(4, lambda now: [(4, now)], 7.0, fixed=True)
        reg.use_rate_cache(cache)
        return reg, out, hz

    fast, out_f, hz_f = build(True)
    full, out_s, hz_s = build(False)
    t = 0
    for k in range(20000):
        t += 10_000 if k != 9000 else -5_000_000  # one clock jump back (a plant restart)
        if k == 4000:  # a rate parameter changes: the shell invalidates the cache
            hz_f["c"] = hz_s["c"] = 40.0
            fast.invalidate_rates()
        if k == 6000:
            assert fast.set_interval(2, 123_457) == full.set_interval(2, 123_457) == 0
        if k == 8000:
            assert fast.set_interval(1, -1) == full.set_interval(1, -1) == 0
        if k == 12000:
            assert fast.set_interval(1, 0) == full.set_interval(1, 0) == 0
        fast.tick(t)
        full.tick(t)
    assert out_f.drain() == out_s.drain()


def test_only_the_offboard_service_consumes_offboard_setpoints():
    """autopilot.loop routes SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET straight to the
    offboard service: every other service must ignore them and send nothing."""
    from vehicle_sim import HOME, SYSID, Stack, wire

    from autopilot.mavlink.mission_service import MissionService
    from autopilot.mavlink.params_service import ParamService
    from autopilot.navigation.mission import MissionStore

    s = Stack()
    others = [ParamService(s.params, s.outbox, SYSID, 1, 40),
              MissionService(MissionStore.from_params(s.params), s.outbox, SYSID, 1, HOME),
              s.heartbeat, s.commands, s.telemetry, s.registry]
    msgs = [M.MAVLink_set_position_target_local_ned_message(5, SYSID, 1, M.MAV_FRAME_LOCAL_NED, 0,
                                                            *([0.5] * 11)),
            M.MAVLink_set_attitude_target_message(5, SYSID, 1, 0, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5),
            M.MAVLink_set_position_target_local_ned_message(5, 0, 0, M.MAV_FRAME_BODY_NED, 0, *([0.5] * 11))]
    for m in msgs:
        for svc in others:
            assert svc.handle(wire(m), ("127.0.0.1", 5), 1_000) is False
    assert s.outbox.drain() == []
