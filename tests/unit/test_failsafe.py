"""Failsafes: each condition fires once, after its vehicle-time timeout, with its configured action."""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import development as dev
from vehicle_sim import Stack, params, ready_vehicle

from autopilot.commander.failsafe import FailsafeAction, FailsafeInputs, FailsafeMonitor
from autopilot.commander.modes import FlightMode

M = dev
S = 1_000_000


def inputs(now_us, **kw):
    base = dict(gcs_last_us=None, offboard_active=False, offboard_last_us=None, sim_link_ok=True,
                estimator_ok=True, pos_W=np.zeros(3))
    base.update(kw)
    return FailsafeInputs(now_us=now_us, **base)


def flying(**overrides):
    v, plant = ready_vehicle(**overrides)
    v.arm(plant.t)
    v.takeoff(2.0)
    plant.run_until(lambda o: o.mode is FlightMode.LOITER, 20.0)
    return v, plant


def test_monitor_fires_on_the_edge_only():
    fs = FailsafeMonitor(params())
    assert fs.update(inputs(0, sim_link_ok=False))[0].condition == "sim_link_loss"
    assert fs.update(inputs(10_000, sim_link_ok=False)) == []
    assert fs.update(inputs(20_000)) == []
    assert fs.update(inputs(30_000, sim_link_ok=False))[0].condition == "sim_link_loss"


def test_monitor_orders_triggers_by_severity():
    fs = FailsafeMonitor(params(GF_ACTION=1, COM_SIM_LOSS_ACT=4))
    trig = fs.update(inputs(0, sim_link_ok=False, pos_W=np.array([500.0, 0.0, 1.0])))
    assert [t.action for t in trig] == [FailsafeAction.DISARM, FailsafeAction.HOLD]


def test_gcs_loss_counts_only_once_a_gcs_was_seen():
    fs = FailsafeMonitor(params())
    assert fs.update(inputs(100 * S)) == []
    trig = fs.update(inputs(100 * S, gcs_last_us=80 * S))  # 20 s > COM_DL_LOSS_T = 10 s
    assert trig[0].condition == "gcs_loss"


def test_gcs_loss_triggers_the_configured_action_after_timeout():
    v, plant = flying(NAV_DLL_ACT=2, COM_DL_LOSS_T=3.0)
    v.notify_gcs_heartbeat(plant.t)
    plant.run(2.9)
    assert v.mode is FlightMode.LOITER
    plant.run(0.2)
    assert v.mode is FlightMode.RTL


def test_gcs_loss_default_action_only_warns():
    v, plant = flying(COM_DL_LOSS_T=1.0)
    v.notify_gcs_heartbeat(plant.t)
    plant.run(1.5)
    assert v.mode is FlightMode.LOITER and v.armed
    assert any("Ground station link lost" in str(e) for o in plant.outputs[-60:] for e in o.events)


def test_offboard_loss_action_is_configurable():
    s = Stack(COM_OBL_ACT=3)
    msg = M.MAVLink_set_position_target_local_ned_message(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                          0, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0)
    s.send(msg)
    s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    s.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    for _ in range(300):
        s.send(msg)
        s.step()
    s.run(s.params["COM_OF_LOSS_T"] + 0.05)
    assert s.v.mode is FlightMode.LAND


def test_sim_link_loss_disarms_by_default():
    v, plant = flying()
    plant.sim_ok = False
    plant.step()
    assert not v.armed


def test_estimator_failure_lands_after_its_timeout():
    v, plant = flying(COM_EKF_FAIL_T=0.5)
    plant.estimator_ok = False
    plant.run(0.45)
    assert v.mode is FlightMode.LOITER
    plant.run(0.1)
    assert v.mode is FlightMode.LAND


def test_estimator_failure_with_an_unusable_estimate_terminates_within_its_timeout():
    v, plant = flying(COM_EKF_FAIL_T=0.5)
    plant.estimator_ok = False
    plant.estimate_usable = False
    plant.run(0.45)
    assert v.armed
    plant.run(0.1)
    assert not v.armed and not v.landed
    texts = [e.text for o in plant.outputs[-15:] for e in o.events]
    assert "Failsafe: estimate unusable - terminate" in texts
    assert "Disarmed (flight termination)" in texts


def test_an_estimator_failsafe_landing_is_escalated_to_termination_when_the_estimate_is_lost():
    v, plant = flying(COM_EKF_FAIL_T=0.5)
    plant.estimator_ok = False
    plant.run(1.0)
    assert v.mode is FlightMode.LAND and v.armed            # landing on the remaining estimate
    plant.estimate_usable = False
    plant.step()
    assert not v.armed


def test_COM_EKF_TERM_0_keeps_the_configured_action():
    v, plant = flying(COM_EKF_FAIL_T=0.5, COM_EKF_TERM=0)
    plant.estimator_ok = False
    plant.estimate_usable = False
    plant.run(1.0)
    assert v.mode is FlightMode.LAND and v.armed


def test_a_usable_estimate_without_failure_is_never_terminated():
    v, plant = flying()
    plant.estimate_usable = False                            # (estimator_ok: no failsafe active)
    plant.run(1.0)
    assert v.armed


def test_controller_failure_terminates_after_COM_CTL_FAIL_T():
    v, plant = flying(COM_CTL_FAIL_T=0.1)
    plant.controller_ok = False
    plant.run(0.09)
    assert v.armed
    plant.run(0.03)
    assert not v.armed
    texts = [e.text for o in plant.outputs[-5:] for e in o.events]
    assert "Failsafe: Controller failure - disarm" in texts


def test_controller_failure_timer_restarts_when_commands_come_back():
    fs = FailsafeMonitor(params(COM_CTL_FAIL_T=0.1))
    for k in range(9):
        assert fs.check(k * 10_000, None, False, None, True, True, None, 1.0, False) == []
    assert fs.check(90_000, None, False, None, True, True, None, 1.0, True) == []
    for k in range(10, 19):
        assert fs.check(k * 10_000, None, False, None, True, True, None, 1.0, False) == []
    trig = fs.check(200_000, None, False, None, True, True, None, 1.0, False)
    assert [t.condition for t in trig] == ["controller_failure"] and trig[0].action is FailsafeAction.DISARM


def test_estimator_not_yet_converged_is_not_a_failure():
    fs = FailsafeMonitor(params())
    for k in range(500):
        assert fs.update(inputs(k * 10_000, estimator_ok=False)) == []


def test_geofence_radius_breach_returns_home():
    v, plant = flying(GF_MAX_HOR_DIST=5.0)
    v.reposition(np.array([8.0, 0.0, 2.0]))
    plant.run_until(lambda o: o.mode is FlightMode.RTL, 20.0)
    assert 5.0 < np.hypot(*plant.pos[:2]) < 5.1
    plant.run_until(lambda o: not o.armed, 60.0)
    assert np.hypot(*plant.pos[:2]) < 0.05


def test_geofence_altitude_breach_holds_when_configured():
    v, plant = flying(GF_MAX_VER_DIST=4.0, GF_ACTION=1)
    v.reposition(np.array([np.nan, np.nan, 6.0]))
    plant.run_until(lambda o: "geofence" in o.failsafes, 20.0)
    assert v.mode is FlightMode.LOITER and plant.pos[2] < 4.1
    plant.run(6.0)
    assert plant.pos[2] < 4.6  # held near the breach point


def test_failsafe_while_disarmed_only_warns():
    v, plant = ready_vehicle()
    plant.sim_ok = False
    out = plant.step()
    assert not out.armed and out.mode is FlightMode.LOITER
    assert any("Simulator link lost" in str(e) for e in out.events)


def test_failsafe_on_the_ground_disarms():
    v, plant = ready_vehicle(COM_EKF_FAIL_T=0.0)
    v.arm(plant.t)
    plant.estimator_ok = False
    plant.step()
    assert not v.armed


def test_heartbeat_is_critical_while_a_failsafe_is_active():
    s = Stack(NAV_DLL_ACT=0, COM_DL_LOSS_T=1.0)
    s.v.arm(s.plant.t)
    s.v.takeoff(2.0)
    s.run(6.0)
    s.v.notify_gcs_heartbeat(s.plant.t)
    s.run(2.0)
    assert s.heartbeat.heartbeat().system_status == M.MAV_STATE_CRITICAL


def test_wall_clock_link_timeouts_scale_with_the_speed_factor():
    v, plant = flying(NAV_DLL_ACT=1, COM_DL_LOSS_T=2.0)
    v.set_link_time_scale(5.0)  # the sim runs 5x faster than the ground station's clock
    v.notify_gcs_heartbeat(plant.t)
    plant.run(9.5)
    assert "gcs_loss" not in plant.outputs[-1].failsafes
    plant.run(1.0)
    assert "gcs_loss" in plant.outputs[-1].failsafes


def test_preflight_auto_disarm_scales_with_the_speed_factor():
    v, plant = ready_vehicle(COM_DISARM_PRFLT=1.0)
    v.set_link_time_scale(4.0)
    v.arm(plant.t)
    plant.run(3.5)
    assert v.armed
    plant.run(1.0)
    assert not v.armed


# --- simulator-link loss on the process's wall clock (design.md §6.2, §6.3) -------------------------
def _hovering_stack(**overrides):
    s = Stack(**overrides)
    s.v.arm(s.plant.t)
    s.v.takeoff(2.0)
    s.plant.run_until(lambda o: o.mode is FlightMode.LOITER, 20.0)
    s.step()
    return s


def test_sim_link_loss_detected_on_the_wall_clock_disarms_at_once_with_no_step():
    s = _hovering_stack()
    t0 = s.plant.t
    events = s.v.sim_link_lost()  # no sensor frame, no step: the shell's wall-clock supervision
    assert not s.v.armed
    texts = [str(e) for e in events]
    assert "Failsafe: Simulator link lost - disarm" in texts and "Disarmed (failsafe)" in texts
    hb = s.heartbeat.heartbeat()
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == M.MAV_STATE_CRITICAL  # disarmed, but the link is down: not STANDBY
    assert s.v.sim_link_lost() == ()  # an edge: once per loss
    assert s.plant.t == t0


def test_sim_link_loss_land_action_enters_land_at_once_and_flies_it_when_frames_return():
    s = _hovering_stack(COM_SIM_LOSS_ACT=3)
    events = s.v.sim_link_lost()
    assert s.v.armed and s.v.mode is FlightMode.LAND
    assert "Failsafe: Simulator link lost - land" in [str(e) for e in events]
    assert s.heartbeat.heartbeat().system_status == M.MAV_STATE_EMERGENCY  # armed, no sensor data
    out = s.step()  # a frame again: the link is back, the landing is flown
    assert out.mode is FlightMode.LAND and "sim_link_loss" not in out.failsafes
    assert s.heartbeat.heartbeat().system_status == M.MAV_STATE_ACTIVE
    s.plant.run_until(lambda o: not o.armed, 60.0)


def test_sim_link_loss_with_action_none_only_warns_and_keeps_the_mode():
    s = _hovering_stack(COM_SIM_LOSS_ACT=0)
    events = s.v.sim_link_lost()
    assert s.v.armed and s.v.mode is FlightMode.LOITER
    assert "Failsafe: Simulator link lost - none" in [str(e) for e in events]


def test_sys_status_reports_the_sensors_unhealthy_while_the_simulator_link_is_lost():
    s = _hovering_stack()
    sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
               | M.MAV_SYS_STATUS_SENSOR_VISION_POSITION)
    ok = s.telemetry.sys_status()[0]
    assert ok.onboard_control_sensors_health & sensors == sensors
    s.telemetry.sim_link_ok = False
    lost = s.telemetry.sys_status()[0]
    assert lost.onboard_control_sensors_present & sensors == sensors  # present, not delivering
    assert lost.onboard_control_sensors_health & (sensors | M.MAV_SYS_STATUS_AHRS) == 0
    assert not lost.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK


def test_a_failed_actuator_the_path_needs_triggers_COM_ACT_FAIL_ACT_once():
    fs = FailsafeMonitor(params())
    assert fs.check(0, None, False, None, True, True, None, 1.0, True, True) == []
    trig = fs.check(10_000, None, False, None, True, True, None, 1.0, True, False)
    assert [t.condition for t in trig] == ["actuator_failure"] and trig[0].action is FailsafeAction.LAND
    assert fs.check(20_000, None, False, None, True, True, None, 1.0, True, False) == []


def test_a_dead_rotor_terminates_with_COM_ACT_TERM_and_lands_without():
    """Design §5.4: a dead rotor is beyond the airframe; the actuator failsafe terminates
    (COM_ACT_TERM = 1, default) instead of COM_ACT_FAIL_ACT's landing, and says so."""
    v, plant = flying()
    plant.actuator_ok, plant.actuator_terminal = False, True
    out = plant.step()
    assert not v.armed
    assert any("rotor lost - terminate" in e.text for e in out.events)
    v, plant = flying(COM_ACT_TERM=0)
    plant.actuator_ok, plant.actuator_terminal = False, True
    plant.run(0.5)
    assert v.mode is FlightMode.LAND and v.armed
    v, plant = flying()
    plant.actuator_ok = False                                   # a stuck tilt: not terminal
    plant.run(0.5)
    assert v.mode is FlightMode.LAND and v.armed
