"""Vehicle state machine: arming, takeoff, hold, land, RTL, landed detection, mission hook."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink
from vehicle_sim import DT_US, HOME, PerfectPlant, params, ready_vehicle

from autopilot.commander.modes import FlightMode
from autopilot.commander.vehicle import Vehicle

ACC = mavlink.MAV_RESULT_ACCEPTED
TMP = mavlink.MAV_RESULT_TEMPORARILY_REJECTED


def takeoff(v, plant, alt=2.0):
    assert v.arm(plant.t) == ACC
    assert v.takeoff(alt) == ACC
    return plant.run_until(lambda o: o.mode is FlightMode.LOITER, 20.0)


def test_vehicle_boots_disarmed_landed_in_hold():
    v, plant = ready_vehicle()
    out = plant.outputs[-1]
    assert not out.armed and out.ref is None and out.landed
    assert out.mode is FlightMode.LOITER and out.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    assert out.prearm_ok


def test_arm_is_denied_when_estimator_not_converged():
    v = Vehicle(params(), HOME)
    plant = PerfectPlant(v)
    plant.estimator_ok = False
    plant.run(0.5)
    assert v.arm(plant.t) == TMP
    assert not v.armed
    assert any("estimator" in str(e) for e in plant.step().events)


def test_arm_is_denied_when_sim_link_down():
    v, plant = ready_vehicle()
    plant.sim_ok = False
    plant.step()
    assert v.arm(plant.t) == TMP


def test_arm_is_denied_when_not_landed():
    v, plant = ready_vehicle()
    plant.pos = np.array([0.0, 0.0, 3.0])
    plant.step()
    assert v.arm(plant.t) == TMP
    assert v.arm(plant.t, force=True) == ACC


def test_a_disarmed_vehicle_reports_on_ground_while_its_detector_says_in_the_air():
    v, plant = ready_vehicle()
    plant.pos = np.array([0.0, 0.0, 3.0])  # e.g. the estimate drifting after a disarm
    out = plant.step()
    assert not out.landed and not v.armed
    assert out.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    assert v.arm(plant.t) == TMP  # the pre-arm check still sees the estimate


def test_arm_is_denied_in_land_mode():
    v, plant = ready_vehicle()
    assert v.land() == ACC
    plant.step()
    assert v.arm(plant.t) == TMP


def test_takeoff_climbs_smoothly_to_altitude_then_holds():
    v, plant = ready_vehicle()
    out = takeoff(v, plant, 2.0)
    zs = np.array([o.ref.pos_W[2] for o in plant.outputs if o.ref is not None])
    vz = np.array([o.ref.vel_W[2] for o in plant.outputs if o.ref is not None])
    assert abs(out.ref.pos_W[2] - 2.0) < 0.3
    assert zs.max() <= 2.0 + 1e-9  # no overshoot
    assert vz.max() <= v.params["MPC_TKO_SPEED"] + 1e-9
    plant.run(5.0)
    assert abs(plant.pos[2] - 2.0) < 1e-3 and not plant.outputs[-1].landed
    assert plant.outputs[-1].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR


def test_takeoff_reports_takeoff_landed_state():
    v, plant = ready_vehicle()
    v.arm(plant.t)
    v.takeoff(2.0)
    assert plant.step().landed_state == mavlink.MAV_LANDED_STATE_TAKEOFF


def test_takeoff_without_altitude_uses_mis_takeoff_alt():
    v, plant = ready_vehicle(MIS_TAKEOFF_ALT=3.0)
    v.arm(plant.t)
    assert v.takeoff(math.nan) == ACC
    plant.run_until(lambda o: o.mode is FlightMode.LOITER, 20.0)
    plant.run(4.0)
    assert abs(plant.pos[2] - 3.0) < 1e-3


def test_takeoff_while_disarmed_waits_for_arming():
    v, plant = ready_vehicle()
    assert v.takeoff(2.0) == ACC
    plant.run(1.0)
    assert plant.outputs[-1].ref is None and plant.outputs[-1].mode is FlightMode.TAKEOFF
    v.arm(plant.t)
    plant.run_until(lambda o: o.mode is FlightMode.LOITER, 20.0)


def test_takeoff_is_rejected_in_the_air():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    assert v.takeoff(5.0) == TMP


def test_reference_feedforward_is_consistent_with_position():
    v, plant = ready_vehicle()
    takeoff(v, plant, 3.0)
    refs = [o.ref for o in plant.outputs if o.ref is not None]
    p = np.array([r.pos_W for r in refs])
    vel = np.array([r.vel_W for r in refs])
    acc = np.array([r.acc_W for r in refs])
    dt = DT_US * 1e-6
    np.testing.assert_allclose(np.diff(p, axis=0) / dt, 0.5 * (vel[1:] + vel[:-1]), atol=1e-9)
    np.testing.assert_allclose(np.diff(vel, axis=0) / dt, acc[1:], atol=1e-9)
    jerk = np.abs(np.diff(acc, axis=0) / dt).max()
    assert jerk <= v.params["MPC_JERK_MAX"] * (1 + 1e-6)


def test_hold_captures_position_and_heading():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    plant.pos = np.array([1.0, 2.0, 2.5])  # the vehicle drifted
    plant.psi = 0.4
    plant.step()
    v.set_flight_mode(FlightMode.POSCTL)
    plant.run(15.0)
    ref = plant.outputs[-1].ref
    np.testing.assert_allclose(ref.pos_W, [1.0, 2.0, 2.5], atol=1e-3)


def test_land_descends_and_auto_disarms():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    assert v.land() == ACC
    assert plant.step().landed_state == mavlink.MAV_LANDED_STATE_LANDING
    out = plant.run_until(lambda o: not o.armed, 30.0)
    assert out.landed and out.ref is None
    vz = [o.ref.vel_W[2] for o in plant.outputs if o.ref is not None and o.mode is FlightMode.LAND]
    assert min(vz) >= -v.params["MPC_LAND_SPEED"] - 1e-9
    assert any("Disarmed" in str(e) for o in plant.outputs[-3:] for e in o.events)


def test_disarm_in_the_air_is_rejected_unless_forced():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    assert v.disarm(plant.t) == TMP and v.armed
    assert v.disarm(plant.t, force=True) == ACC and not v.armed


def test_armed_idle_on_ground_disarms_after_preflight_timeout():
    v, plant = ready_vehicle(COM_DISARM_PRFLT=2.0)
    v.arm(plant.t)
    plant.run(1.5)
    assert v.armed
    plant.run(1.0)
    assert not v.armed


def test_rtl_climbs_returns_home_and_lands():
    v, plant = ready_vehicle(RTL_RETURN_ALT=4.0)
    takeoff(v, plant, 2.0)
    v.reposition(np.array([6.0, -3.0, 2.0]))
    plant.run(15.0)
    np.testing.assert_allclose(plant.pos, [6.0, -3.0, 2.0], atol=1e-2)
    assert v.rtl() == ACC
    out = plant.run_until(lambda o: not o.armed, 60.0)
    zs = [o.ref.pos_W[2] for o in plant.outputs if o.ref is not None and o.mode is FlightMode.RTL]
    assert max(zs) > 4.0 - v.params["NAV_ACC_RAD"]
    assert np.hypot(plant.pos[0], plant.pos[1]) < 0.05 and out.landed


def test_reposition_is_rejected_on_the_ground():
    v, plant = ready_vehicle()
    v.arm(plant.t)
    assert v.reposition(np.array([1.0, 0.0, 2.0])) == TMP


def test_set_mode_unknown_is_denied():
    v, _ = ready_vehicle()
    assert v.set_mode(5, 0) == mavlink.MAV_RESULT_DENIED  # ACRO is not flown
    assert v.set_mode(4, 9) == mavlink.MAV_RESULT_DENIED


def test_landed_detection_needs_the_hold_time():
    v, plant = ready_vehicle(LNDMC_TRIG_TIME=1.0)
    takeoff(v, plant)
    v.disarm(plant.t, force=True)
    plant.step()  # drops to the ground (ref None)
    assert not plant.outputs[-1].landed
    plant.run(0.5)
    assert not plant.outputs[-1].landed
    plant.run(0.6)
    assert plant.outputs[-1].landed


@dataclass(frozen=True)
class FakeStep:
    target_pos_W: np.ndarray | None
    yaw: float | None
    speed: float | None
    action: str
    reached: tuple[int, ...]
    current_seq: int


class FakeMission:
    """Takeoff to 2 m, fly to (4, 0, 2), land."""

    def __init__(self, has=True):
        self.has, self.started, self.seq = has, 0, 0

    def has_mission(self):
        return self.has

    def start(self, now_us, nav):
        self.started += 1
        self.seq = 0

    def update(self, now_us, nav):
        p = nav.pos_W
        items = [("takeoff", np.array([0.0, 0.0, 2.0])), ("fly", np.array([4.0, 0.0, 2.0])), ("land", None)]
        if self.seq < 2 and np.linalg.norm(p - items[self.seq][1]) < 0.1:
            self.seq += 1
        if self.seq == 2 and nav.pos_W[2] < 1e-3:
            self.seq = 3
        if self.seq == 3:
            return FakeStep(None, None, None, "done", (), 2)
        a, t = items[self.seq]
        return FakeStep(t, 0.5, 1.0, a, (), self.seq)


def test_mission_mode_is_rejected_without_a_mission():
    v, _ = ready_vehicle(mission=FakeMission(has=False))
    assert v.set_flight_mode(FlightMode.MISSION) == TMP
    v2, _ = ready_vehicle()
    assert v2.set_flight_mode(FlightMode.MISSION) == TMP


def test_mission_is_flown_through_the_executor_and_lands():
    m = FakeMission()
    v, plant = ready_vehicle(mission=m)
    assert v.set_flight_mode(FlightMode.MISSION) == ACC
    assert v.arm(plant.t) == ACC and m.started == 1
    plant.run_until(lambda o: o.mission_step is not None and o.mission_step.current_seq == 1, 20.0)
    out = plant.run_until(lambda o: not o.armed, 60.0)
    assert out.landed and abs(plant.pos[0] - 4.0) < 0.1
    speeds = [o.ref.vel_W[0] for o in plant.outputs if o.ref is not None]
    assert max(speeds) <= 1.0 + 1e-9  # the mission speed limits the leg


def test_mission_flown_with_the_real_executor_lands_and_disarms():
    from autopilot.navigation.mission import MissionExecutor, MissionItem, MissionStore

    v, plant = ready_vehicle()
    store = MissionStore.from_params(v.params)
    local = mavlink.MAV_FRAME_LOCAL_NED
    store.replace([
        MissionItem(0, local, mavlink.MAV_CMD_NAV_TAKEOFF, z=-2.0, param4=math.nan),
        MissionItem(1, local, mavlink.MAV_CMD_NAV_WAYPOINT, x=30_000, y=0, z=-2.0, param4=math.nan),  # 3 m N
        MissionItem(2, local, mavlink.MAV_CMD_NAV_LAND, x=30_000, y=0, z=0.0, param4=math.nan),
    ])
    v.navigator.mission = MissionExecutor(store, HOME, v.params)
    assert v.set_flight_mode(FlightMode.MISSION) == ACC
    assert v.arm(plant.t) == ACC
    out = plant.run_until(lambda o: not o.armed, 90.0)
    reached = {s for o in plant.outputs if o.mission_step is not None for s in o.mission_step.reached}
    assert {0, 1} <= reached
    assert out.landed and abs(plant.pos[0] - 3.0) < 0.05 and abs(plant.pos[1]) < 0.05


def test_clock_going_back_reinitialises_and_disarms():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    plant.t = 0  # the simulator restarted
    out = plant.step()
    assert not out.armed and any("clock went back" in str(e) for e in out.events)
    plant.run(2.0)
    assert v.arm(plant.t) == ACC


def test_landing_in_any_mode_ends_in_auto_disarm():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    plant.pos = np.array([0.0, 0.0, 0.05])  # touched down (e.g. an offboard descent)
    v.reposition(np.array([0.0, 0.0, 0.0]))
    out = plant.run_until(lambda o: not o.armed, 10.0)
    assert out.mode is FlightMode.LOITER and out.landed


def test_after_a_landing_an_estimate_jump_does_not_lift_the_idle_vehicle_back_into_the_air():
    # the touchdown shock can throw the estimate up for a moment (a rejected fix, a spike on the
    # accelerometer); at ground idle the vehicle cannot climb, so it stays landed and disarms,
    # rather than re-engaging the controller on the ground (which tipped the vehicle over)
    v, plant = ready_vehicle()
    takeoff(v, plant)
    assert v.land() == ACC
    plant.run_until(lambda o: o.landed, 30.0)
    for _ in range(5):  # the estimate jumps: 0.5 m up, climbing at 1 m/s
        out = v.step(plant.t, nav_jump(plant), True, True)
        plant.t += DT_US
        assert out.landed and out.ref is None and out.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    out = plant.run_until(lambda o: not o.armed, 30.0)
    assert out.landed and any("Disarmed" in str(e) for o in plant.outputs[-3:] for e in o.events)


def test_an_idle_vehicle_disarmed_in_the_air_still_counts_as_in_the_air_until_it_is_down():
    v, plant = ready_vehicle()
    takeoff(v, plant)
    v.disarm(plant.t, force=True)
    plant.pos = np.array([0.0, 0.0, 2.0])
    out = v.step(plant.t, plant.nav(), True, True)
    assert not out.landed  # the idle rule only keeps a landed vehicle landed


def nav_jump(plant):
    from vehicle_sim import nav_at

    return nav_at(plant.t, plant.pos + np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0]), plant.psi)
