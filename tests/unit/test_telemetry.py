"""Telemetry: NED/FRD conversion, global positions about home, SYS_STATUS bits, stream rates."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import HOME, Stack, nav_at, wire

from autopilot.mavlink.telemetry import (
    ControllerSummary,
    EstimatorSummary,
    SensorHealth,
    TelemetrySnapshot,
)
from autopilot.model.datatypes import ActuatorCommand

M = dev
EST = EstimatorSummary(ok=True, attitude_ok=True, velocity_ok=True, position_ok=True,
                       pos_var_m2=(1e-4, 1e-4, 4e-4), vel_ratio=0.1, pos_horiz_ratio=0.2, pos_vert_ratio=0.3,
                       mag_ratio=0.4)
CMD = ActuatorCommand(time_us=10_000, w1=0.5, tail=-0.2, w3=0.6, a1=0.1, a3=-1.0, armed=True)
CTRL = ControllerSummary(v_ad=0.12, increments=(0.01, -0.02, 0.03, 0.0, 0.0), saturated=False, actuators=CMD)


def full(stack):
    return lambda out: TelemetrySnapshot(out.time_us, stack.v.nav, out, EST, CTRL, SensorHealth())


def one(stack, kind, snap=None):
    if snap is not None:
        stack.telemetry.update(snap)
    fn = {"ATTITUDE": stack.telemetry.attitude, "LOCAL_POSITION_NED": stack.telemetry.local_position,
          "GLOBAL_POSITION_INT": stack.telemetry.global_position, "SYS_STATUS": stack.telemetry.sys_status,
          "ATTITUDE_QUATERNION": stack.telemetry.attitude_quaternion}[kind]
    msgs = fn()
    assert len(msgs) == 1
    return wire(msgs[0])


def test_attitude_is_reported_in_ned_frd():
    s = Stack()
    n = nav_at(123_456_000, (1.0, 2.0, 3.0), psi=0.3, theta=0.2)
    n = type(n)(**{**{f: getattr(n, f) for f in n.__slots__}, "omega_B": np.array([0.1, 0.2, 0.3])})
    a = one(s, "ATTITUDE", TelemetrySnapshot(n.time_us, n, None))
    assert a.time_boot_ms == 123_456
    assert math.isclose(a.pitch, -0.2, abs_tol=1e-6) and math.isclose(a.yaw, -0.3, abs_tol=1e-6)
    assert math.isclose(a.rollspeed, 0.1, abs_tol=1e-6) and math.isclose(a.pitchspeed, -0.2, abs_tol=1e-6)
    assert math.isclose(a.yawspeed, -0.3, abs_tol=1e-6)
    q = one(s, "ATTITUDE_QUATERNION")
    assert math.isclose(math.sqrt(q.q1**2 + q.q2**2 + q.q3**2 + q.q4**2), 1.0, rel_tol=1e-6)


def test_local_and_global_position_are_about_home():
    s = Stack()
    n = nav_at(1_000_000, (10.0, -5.0, 2.0), vel=(1.0, -0.5, 0.2), psi=-math.pi / 2)  # 5 m east, 2 m up
    snap = TelemetrySnapshot(n.time_us, n, None)
    lp = one(s, "LOCAL_POSITION_NED", snap)
    np.testing.assert_allclose([lp.x, lp.y, lp.z, lp.vx, lp.vy, lp.vz], [10, 5, -2, 1, 0.5, -0.2], rtol=1e-6)
    g = one(s, "GLOBAL_POSITION_INT")
    lat, lon, alt = HOME.to_global(10.0, 5.0, -2.0)
    assert g.lat == round(lat * 1e7) and g.lon == round(lon * 1e7)
    assert g.alt == round(alt * 1000) and g.relative_alt == 2000
    assert (g.vx, g.vy, g.vz) == (100, 50, -20)
    assert g.hdg == 9000  # yaw_NED = +90 deg: facing east


def test_sys_status_has_sensor_bits_and_prearm_check():
    s = Stack()
    s.step(full(s))
    st = one(s, "SYS_STATUS")
    for bit in (M.MAV_SYS_STATUS_SENSOR_3D_GYRO, M.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                M.MAV_SYS_STATUS_SENSOR_3D_MAG,
                M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, M.MAV_SYS_STATUS_SENSOR_VISION_POSITION,
                M.MAV_SYS_STATUS_AHRS, M.MAV_SYS_STATUS_PREARM_CHECK):
        assert st.onboard_control_sensors_present & bit
        assert st.onboard_control_sensors_enabled & bit
        assert st.onboard_control_sensors_health & bit
    assert not st.onboard_control_sensors_enabled & M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS  # disarmed
    s.plant.estimator_ok = False
    out = s.plant.step()
    st = one(s, "SYS_STATUS", TelemetrySnapshot(out.time_us, s.v.nav, out,
                                                EstimatorSummary(False, False, False, False),
                                                CTRL, SensorHealth(mag=False)))
    assert not st.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    assert not st.onboard_control_sensors_health & M.MAV_SYS_STATUS_AHRS
    assert not st.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_MAG


def test_sys_status_clears_the_motor_outputs_and_propulsion_health_of_a_failed_actuator():
    s = Stack()
    s.v.arm(s.plant.t)
    s.v.takeoff(2.0)
    s.run(0.5, full(s))
    out = s.plant.step()
    outputs, prop = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, M.MAV_SYS_STATUS_SENSOR_PROPULSION
    ok = one(s, "SYS_STATUS", TelemetrySnapshot(out.time_us, s.v.nav, out, EST, CTRL, SensorHealth()))
    bad = one(s, "SYS_STATUS", TelemetrySnapshot(out.time_us, s.v.nav, out, EST, CTRL,
                                                 SensorHealth(actuators=False)))
    for st in (ok, bad):  # present and enabled while armed, whatever their health
        assert st.onboard_control_sensors_present & outputs and st.onboard_control_sensors_present & prop
        assert st.onboard_control_sensors_enabled & outputs and st.onboard_control_sensors_enabled & prop
    assert ok.onboard_control_sensors_health & outputs and ok.onboard_control_sensors_health & prop
    assert not bad.onboard_control_sensors_health & (outputs | prop)
    # nothing else changes: every sensor and controller bit as before
    assert bad.onboard_control_sensors_health == ok.onboard_control_sensors_health & ~(outputs | prop)
    sat = ControllerSummary(v_ad=0.0, increments=(0.0,) * 5, saturated=True, actuators=CMD)
    st = one(s, "SYS_STATUS", TelemetrySnapshot(out.time_us, s.v.nav, out, EST, sat, SensorHealth()))
    assert not st.onboard_control_sensors_health & outputs and st.onboard_control_sensors_health & prop


def test_a_failed_actuator_in_the_fault_log_leaves_the_sensors_healthy_and_the_actuators_not():
    from autopilot.fault_log import FaultLog
    from autopilot.mavlink.snapshot import sensor_health

    class Frame:
        gps = None

    log = FaultLog()
    assert sensor_health(Frame(), log).actuators
    log.add_actuator("servo", 1, "stuck", 5)
    h = sensor_health(Frame(), log)
    assert not h.actuators and all((h.gyro, h.accel, h.mag, h.baro, h.vision))
    log = FaultLog()
    log.update(5, [("mag", "off", 5)], False, None)
    h = sensor_health(Frame(), log)
    assert h.actuators and not h.mag


def test_streams_run_at_their_default_rates_in_vehicle_time():
    s = Stack()
    s.drain()
    s.run(2.0, full(s))
    counts = {}
    for m in s.drain():
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    p = s.params
    assert counts["ATTITUDE"] == 2 * p["SR_ATTITUDE"]
    assert counts["LOCAL_POSITION_NED"] == 2 * p["SR_LOCAL_POS"]
    assert counts["SYS_STATUS"] == 2 * p["SR_SYS_STATUS"]
    assert counts["EXTENDED_SYS_STATE"] == 2 * p["SR_EXT_STATE"]
    assert counts["HEARTBEAT"] == 2
    assert counts["NAMED_VALUE_FLOAT"] == 2 * p["SR_NAMED_VALUE"] * 8  # v_ad, 5 increments, sat, act_meas


def test_a_rate_parameter_takes_effect_live():
    s = Stack()
    s.params.set("SR_ATTITUDE", 5.0)
    s.drain()
    s.run(2.0)
    assert sum(m.get_type() == "ATTITUDE" for m in s.drain()) == 10


def test_every_stream_encodes_with_a_mavlink2_encoder():
    s = Stack()
    s.v.arm(s.plant.t)
    s.v.takeoff(2.0)
    s.run(2.0, full(s))
    kinds = set()
    for m in s.drain():
        wire(m)
        kinds.add(m.get_type())
    for k in ("SYS_STATUS", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
              "HOME_POSITION", "EXTENDED_SYS_STATE", "POSITION_TARGET_LOCAL_NED", "SERVO_OUTPUT_RAW",
              "ACTUATOR_OUTPUT_STATUS", "ESTIMATOR_STATUS", "NAMED_VALUE_FLOAT", "HEARTBEAT", "STATUSTEXT",
              "CURRENT_MODE"):
        assert k in kinds, k


def test_extended_sys_state_reports_the_landed_state():
    s = Stack()
    s.step()
    e = s.telemetry.extended_sys_state()[0]
    assert e.landed_state == M.MAV_LANDED_STATE_ON_GROUND and e.vtol_state == M.MAV_VTOL_STATE_UNDEFINED
    s.v.arm(s.plant.t)
    s.v.takeoff(2.0)
    s.step()
    assert s.telemetry.extended_sys_state()[0].landed_state == M.MAV_LANDED_STATE_TAKEOFF
    s.run(8.0)
    assert s.telemetry.extended_sys_state()[0].landed_state == M.MAV_LANDED_STATE_IN_AIR


def test_position_target_echoes_the_reference_in_ned():
    s = Stack()
    s.v.arm(s.plant.t)
    s.v.takeoff(2.0)
    s.run(1.0)
    t = wire(s.telemetry.position_target()[0])
    r = s.plant.outputs[-1].ref
    assert t.coordinate_frame == M.MAV_FRAME_LOCAL_NED and t.type_mask == 0
    assert math.isclose(t.z, -r.pos_W[2], rel_tol=1e-6) and math.isclose(t.vz, -r.vel_W[2], rel_tol=1e-6)


def test_actuator_outputs_map_the_command():
    s = Stack()
    s.step(full(s))
    raw = wire(s.telemetry.servo_output_raw()[0])
    assert (raw.servo1_raw, raw.servo2_raw, raw.servo3_raw, raw.servo4_raw, raw.servo5_raw) == \
        (1500, 1400, 1600, 1550, 1000)
    assert (raw.servo6_raw, raw.servo7_raw, raw.servo8_raw) == (1500, 1500, 1500)   # the pitches at β0
    st = wire(s.telemetry.actuator_output_status()[0])
    assert st.active == 8
    np.testing.assert_allclose(st.actuator[:8], CMD.as_array(), rtol=1e-6)


def test_estimator_status_carries_flags_and_ratios():
    s = Stack()
    s.step(full(s))
    e = wire(s.telemetry.estimator_status()[0])
    assert e.flags & M.ESTIMATOR_ATTITUDE and e.flags & M.ESTIMATOR_POS_HORIZ_REL
    assert math.isclose(e.pos_horiz_ratio, 0.2, rel_tol=1e-6)
    assert math.isclose(e.pos_horiz_accuracy, math.sqrt(2e-4), rel_tol=1e-5)


def test_named_values_carry_controller_internals():
    s = Stack()
    s.step(full(s))
    vals = {m.name: m.value for m in map(wire, s.telemetry.named_values())}
    assert math.isclose(vals["v_ad"], 0.12, rel_tol=1e-6) and vals["sat"] == 0.0
    assert math.isclose(vals["indi_dM"], -0.02, rel_tol=1e-6)


def test_vehicle_events_become_statustext():
    s = Stack()
    s.drain()
    s.v.arm(s.plant.t)
    s.step()
    texts = [(m.severity, m.text) for m in s.drain() if m.get_type() == "STATUSTEXT"]
    assert any(t == "Armed" for _, t in texts)


def test_long_statustext_is_chunked():
    from autopilot.mavlink.heartbeat import statustext
    msgs = statustext("y" * 100, msg_id=7)
    assert [m.chunk_seq for m in msgs] == [0, 1, 2] and msgs[-1].text == ""
    for m in msgs:
        wire(m)


def test_summaries_are_built_from_the_ekf_health_and_control_output():
    from types import SimpleNamespace as NS

    sensor = NS(test_ratio=0.5)
    h = NS(initialised=True, diverged=False, starved=False, starved_imu=False, starved_fix=False,
           cov_diag=np.arange(15) * 1e-3, fix=sensor, baro=NS(test_ratio=0.25), mag=NS(test_ratio=0.75))
    e = EstimatorSummary.from_ekf_health(h)
    assert e.ok and e.position_ok and e.pos_var_m2 == (0.0, 1e-3, 2e-3) and e.att_var_rad2[0] == 6e-3
    assert (e.pos_horiz_ratio, e.pos_vert_ratio, e.mag_ratio) == (0.5, 0.25, 0.75)
    assert not EstimatorSummary.from_ekf_health(NS(**{**vars(h), "diverged": True})).ok
    c = ControllerSummary.from_control(NS(v_ad=0.3, delta_tau=(1.0, 2.0, 3.0), delta_force=(4.0, 5.0),
                                          saturated=True), CMD)
    assert c.increments == (1.0, 2.0, 3.0, 4.0, 5.0) and c.saturated and c.actuators is CMD


def test_sys_status_reports_the_geofence_present_enabled_and_healthy_unless_breached():
    import dataclasses

    gf = M.MAV_SYS_STATUS_GEOFENCE

    def bits(stack, out):
        snap = TelemetrySnapshot(out.time_us, stack.v.nav, out, EST, CTRL, SensorHealth())
        st = one(stack, "SYS_STATUS", snap)
        return (bool(st.onboard_control_sensors_present & gf), bool(st.onboard_control_sensors_enabled & gf),
                bool(st.onboard_control_sensors_health & gf))

    s = Stack()  # defaults: GF_ACTION RTL, a 100 m cylinder, 30 m ceiling
    out = s.plant.step()
    assert bits(s, out) == (True, True, True)
    assert bits(s, dataclasses.replace(out, failsafes=("geofence",))) == (True, True, False)
    s = Stack(GF_MAX_HOR_DIST=0.0)  # the ceiling alone is a fence
    assert bits(s, s.plant.step()) == (True, True, True)
    for off in ({"GF_ACTION": 0}, {"GF_MAX_HOR_DIST": 0.0, "GF_MAX_VER_DIST": 0.0}):
        s = Stack(**off)
        assert bits(s, s.plant.step()) == (False, False, False)


def test_the_plants_ground_truth_is_forwarded_on_request_only_and_round_trips():
    from autopilot.mavlink.hil_codec import UNKNOWN_TRUTH, HilCodec
    from autopilot.model.datatypes import TruthState

    s = Stack()
    truth = TruthState(time_us=5_000_000, pos_W=np.array([1.0, -2.0, 3.0]), vel_W=np.array([0.1, 0.2, -0.3]),
                       q_WB=np.array([0.9, 0.1, -0.2, 0.3]) / np.linalg.norm([0.9, 0.1, -0.2, 0.3]),
                       omega_B=np.array([0.01, -0.02, 0.03]), accel_W=np.array([0.5, 0.0, -0.5]))
    s.drain()
    s.run(1.0, lambda out: TelemetrySnapshot(out.time_us, s.v.nav, out, truth=truth))
    assert not any(m.get_type() == "HIL_STATE_QUATERNION" for m in s.drain())  # SR_TRUTH 0: off
    s.params.set("SR_TRUTH", 50.0)
    s.run(1.0, lambda out: TelemetrySnapshot(out.time_us, s.v.nav, out, truth=truth))
    got = [wire(m) for m in s.drain() if m.get_type() == "HIL_STATE_QUATERNION"]
    assert len(got) == 50
    back = HilCodec(HOME).decode_truth(got[-1])  # the plant's own encoding, decoded back
    assert back.time_us == truth.time_us
    assert np.allclose(back.q_WB, truth.q_WB, atol=1e-6)
    assert np.allclose(back.omega_B, truth.omega_B, atol=1e-6)
    assert np.allclose(back.pos_W, truth.pos_W, atol=0.02) and np.allclose(back.vel_W, truth.vel_W, atol=0.01)
    s.telemetry.update(TelemetrySnapshot(s.plant.t, s.v.nav, None, truth=UNKNOWN_TRUTH))
    assert s.telemetry.hil_state_quaternion() == []  # nothing before the plant's first truth


def test_the_blade_pitches_are_servo_outputs_6_to_8():
    """All eight control signals reach a ground station: b1, b2, b3 on channels 6-8, signed
    1500 + 500 s like the tail and the tilts (docs/mavlink.md)."""
    s = Stack()
    s.step(full(s))
    a = s.telemetry._actuators()
    s.telemetry.snap.controller.actuators = dataclasses.replace(a, b1=0.4, b2=-1.0, b3=2.0)
    raw = wire(s.telemetry.servo_output_raw()[0])
    assert (raw.servo6_raw, raw.servo7_raw, raw.servo8_raw) == (1700, 1000, 2000)   # clamped at ±1
