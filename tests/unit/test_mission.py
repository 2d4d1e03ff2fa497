"""Mission items, store and executor: the executor flies a mission on a simulated nav state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.model.datatypes import NavState
from autopilot.model.geo import Home
from autopilot.navigation.mission import (
    MissionExecutor,
    MissionItem,
    MissionStep,
    MissionStore,
    item_target_W,
    validate_item,
)
from autopilot.params.store import SCHEMA_DIR, ParamSpec, ParamStore, load_schema

HOME = Home(47.397742, 8.545594, 488.0)
LAT, LON = round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7)
DT_US = 10_000
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
# The vehicle parameters the executor reads (declared in vehicle.yaml); stand-ins if absent.
VEHICLE_PARAMS = {"MIS_TAKEOFF_ALT": (2.5, 0.5, 100.0, "m"), "NAV_ACC_RAD": (0.3, 0.05, 10.0, "m"),
                  "RTL_RETURN_ALT": (5.0, 0.5, 100.0, "m"), "LNDMC_ALT_GND": (0.15, 0.01, 2.0, "m"),
                  "LNDMC_Z_VEL_MAX": (0.25, 0.01, 2.0, "m/s")}


def make_params(**overrides) -> ParamStore:
    specs = load_schema(SCHEMA_DIR)
    for name, (default, lo, hi, unit) in VEHICLE_PARAMS.items():
        if name not in specs:
            specs[name] = ParamSpec(name, "vehicle", default, lo, hi, unit, f"{name} (test stand-in)")
    store = ParamStore(specs, None, persist=False)
    for k, v in overrides.items():
        store.set(k, v)
    return store


def nav(pos, vel=(0.0, 0.0, 0.0), yaw=0.0, t_us=0) -> NavState:
    z3 = np.zeros(3)
    return NavState(time_us=t_us, pos_W=np.array(pos, float), vel_W=np.array(vel, float),
                    q_WB=np.array([1.0, 0, 0, 0]), euler=(0.0, 0.0, yaw), omega_B=z3, accel_W=z3,
                    gyro_bias=z3, accel_bias=z3)


class SimNav:
    """Moves straight toward the step's target at its speed (a default 1 m/s when None)."""

    def __init__(self, pos=(0.0, 0.0, 0.0), yaw=0.3):
        self.pos = np.array(pos, float)
        self.vel = np.zeros(3)
        self.yaw = yaw

    def state(self, t_us):
        return nav(self.pos, self.vel, self.yaw, t_us)

    def follow(self, step: MissionStep):
        if step.target_pos_W is None:
            self.vel = np.zeros(3)
            return
        d = step.target_pos_W - self.pos
        dist = float(np.linalg.norm(d))
        v = step.speed if step.speed is not None else 1.0
        move = min(dist, v * DT_US / 1e6)
        new = self.pos + (d / dist * move if dist > 0 else 0.0)
        self.vel = (new - self.pos) / (DT_US / 1e6)
        self.pos = new
        if step.yaw is not None:
            self.yaw = step.yaw


def fly(executor: MissionExecutor, sim: SimNav, max_s=200.0):
    """Run until 'done'; returns (steps, reached with their times)."""
    executor.start(0, sim.state(0))
    steps, reached = [], []
    for k in range(1, int(max_s * 1e6 / DT_US)):
        t = k * DT_US
        step = executor.update(t, sim.state(t))
        steps.append((t, step))
        reached += [(seq, t) for seq in step.reached]
        if step.action == "done":
            return steps, reached
        sim.follow(step)
    raise AssertionError("mission did not finish")


def five_items() -> list[MissionItem]:
    return [
        MissionItem(0, REL, M.MAV_CMD_NAV_TAKEOFF, param4=math.nan, z=3.0),
        MissionItem(1, REL, M.MAV_CMD_NAV_WAYPOINT, param1=1.0, param2=0.3, param4=90.0, x=LAT + 900, y=LON,
                    z=3.0),
        MissionItem(2, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, param4=math.nan, x=LAT + 900,
                    y=LON + 1300, z=HOME.alt_m + 4.0),
        MissionItem(3, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, param4=math.nan, x=0, y=50_000, z=-2.5),
        MissionItem(4, REL, M.MAV_CMD_NAV_LAND, param4=math.nan),
    ]


def executor_for(items, **params):
    store = MissionStore()
    store.replace(items)
    return MissionExecutor(store, HOME, make_params(**params)), store


def test_the_executor_flies_the_items_in_order_reports_each_reached_and_then_done():
    ex, store = executor_for(five_items())
    assert ex.has_mission()
    steps, reached = fly(ex, SimNav())
    assert [seq for seq, _ in reached] == [0, 1, 2, 3, 4]
    actions = [s.action for _, s in steps]
    first = {a: actions.index(a) for a in ("takeoff", "fly", "land", "done")}
    assert first["takeoff"] < first["fly"] < first["land"] < first["done"] == len(actions) - 1
    assert steps[-1][1].current_seq == 4 and store.state == M.MISSION_STATE_COMPLETE
    assert [s.current_seq for _, s in steps] == sorted(s.current_seq for _, s in steps)  # monotonic
    assert abs(steps[-1][1].target_pos_W[2]) < 1e-9  # landed at ground level


def test_waypoint_targets_are_converted_to_the_paper_world_frame():
    items = five_items()
    wp1 = item_target_W(items[1], HOME)
    assert wp1[0] == pytest.approx(900e-7 * math.pi / 180 * 6378137.0, rel=1e-9) and wp1[0] > 9.9
    assert wp1[1] == pytest.approx(0.0) and wp1[2] == pytest.approx(3.0)
    wp2 = item_target_W(items[2], HOME)
    assert wp2[1] < -9.0 and wp2[2] == pytest.approx(4.0)  # east is -y in W; AMSL minus home
    np.testing.assert_allclose(item_target_W(items[3], HOME), [0.0, -5.0, 2.5])  # NED (0, 5, -2.5)


def test_a_waypoint_is_held_for_param1_seconds_before_it_counts_as_reached():
    ex, _ = executor_for(five_items())
    sim = SimNav()
    target = item_target_W(five_items()[1], HOME)
    ex.start(0, sim.state(0))
    t_inside = t_reached = None
    for k in range(1, 10_000):
        t = k * DT_US
        step = ex.update(t, sim.state(t))
        if t_inside is None and step.current_seq == 1 and np.linalg.norm(sim.pos - target) <= 0.3:
            t_inside = t
        if 1 in step.reached:
            t_reached = t
            break
        sim.follow(step)
    assert t_inside is not None and t_reached - t_inside == pytest.approx(1_000_000, abs=DT_US)


def test_waypoint_yaw_param4_is_ned_degrees_and_nan_keeps_the_heading_in_mode_0():
    ex, _ = executor_for(five_items(), MIS_YAW_MODE=0)
    steps, _ = fly(ex, SimNav(yaw=0.3))
    yaw_takeoff = [s.yaw for _, s in steps if s.current_seq == 0]
    yaw_wp1 = [s.yaw for _, s in steps if s.current_seq == 1]
    yaw_wp2 = [s.yaw for _, s in steps if s.current_seq == 2]
    assert all(y == pytest.approx(0.3) for y in yaw_takeoff)
    assert all(y == pytest.approx(-math.pi / 2) for y in yaw_wp1)  # 90 deg NED (east) -> psi_W = -pi/2
    assert all(y == pytest.approx(-math.pi / 2) for y in yaw_wp2)  # NaN: keep


def test_yaw_mode_1_faces_the_waypoint_while_far():
    items = [MissionItem(0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, param4=math.nan, x=0, y=-100_000,
                         z=-2.0)]  # 10 m west
    ex, _ = executor_for(items, MIS_YAW_MODE=1)
    ex.start(0, nav((0, 0, 2.0)))
    step = ex.update(DT_US, nav((0, 0, 2.0)))
    assert step.yaw == pytest.approx(math.pi / 2)  # west is +y in W: psi_W = +pi/2


def test_acceptance_radius_zero_uses_nav_acc_rad_as_a_sphere():
    items = [MissionItem(0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=100_000, y=0, z=-2.0),
             MissionItem(1, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=0, y=0, z=-2.0)]
    ex, _ = executor_for(items, NAV_ACC_RAD=0.5)
    ex.start(0, nav((0, 0, 2.0)))
    assert ex.update(DT_US, nav((10.0, 0.3, 2.0 + 0.45))).reached == ()  # 0.54 m away
    assert ex.update(2 * DT_US, nav((10.0, 0.3, 2.0 + 0.35))).reached == (0,)  # 0.46 m away


def test_change_speed_sets_the_cruise_speed_clamped_and_minus_2_restores_the_vehicle_default():
    local = M.MAV_FRAME_LOCAL_NED
    items = [MissionItem(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=1.5),
             MissionItem(1, local, M.MAV_CMD_NAV_WAYPOINT, x=20_000, y=0, z=-2.0),
             MissionItem(2, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=50.0),
             MissionItem(3, local, M.MAV_CMD_NAV_WAYPOINT, x=0, y=0, z=-2.0),
             MissionItem(4, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=0, param2=-2),
             MissionItem(5, local, M.MAV_CMD_NAV_WAYPOINT, x=20_000, y=0, z=-2.0)]
    ex, _ = executor_for(items, MIS_SPEED_MAX=4.0)
    steps, reached = fly(ex, SimNav((0, 0, 2.0)))
    flying = [s for _, s in steps if s.action == "fly"]
    speed = {seq: {s.speed for s in flying if s.current_seq == seq} for seq in (1, 3, 5)}
    assert speed == {1: {1.5}, 3: {4.0}, 5: {None}}  # None: the vehicle's MPC_XY_CRUISE
    assert [seq for seq, _ in reached] == [0, 1, 2, 3, 4, 5]  # DO items are reported as reached too


def test_takeoff_altitude_zero_uses_mis_takeoff_alt_and_climbs_vertically():
    items = [MissionItem(0, REL, M.MAV_CMD_NAV_TAKEOFF, param4=math.nan, z=0.0)]
    ex, _ = executor_for(items)
    ex.start(0, nav((1.0, 2.0, 0.0)))
    step = ex.update(DT_US, nav((1.0, 2.0, 0.0)))
    assert step.action == "takeoff" and step.speed is None
    np.testing.assert_allclose(step.target_pos_W, [1.0, 2.0, ex.params["MIS_TAKEOFF_ALT"]])


def test_land_is_reached_only_when_down_and_slow():
    items = [MissionItem(0, REL, M.MAV_CMD_NAV_LAND, param4=math.nan)]
    ex, _ = executor_for(items)
    ex.start(0, nav((3.0, 4.0, 2.0)))
    step = ex.update(DT_US, nav((3.0, 4.0, 2.0)))
    assert step.action == "land"
    np.testing.assert_allclose(step.target_pos_W, [3.0, 4.0, 0.0])  # lat = lon = 0: land where we are
    assert ex.update(2 * DT_US, nav((3.0, 4.0, 0.05), vel=(0, 0, -0.5))).reached == ()
    assert ex.update(3 * DT_US, nav((3.0, 4.0, 0.3), vel=(0, 0, -0.05))).reached == ()
    assert ex.update(4 * DT_US, nav((3.0, 4.0, 0.05), vel=(0, 0, -0.05))).reached == (0,)


def test_a_land_after_a_waypoint_descends_below_the_waypoint_not_where_it_was_reached():
    # reached on the 0.3 m sphere while still moving toward it: PX4 stops at a waypoint that a
    # landing follows, so the touchdown point is the waypoint, whatever the arrival
    items = [MissionItem(0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, param2=0.3, param4=math.nan,
                         x=40_000, y=0, z=-3.0),
             MissionItem(1, REL, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=2.0),
             MissionItem(2, REL, M.MAV_CMD_NAV_LAND, param4=math.nan)]
    ex, _ = executor_for(items)
    ex.start(0, nav((0.0, 0.0, 3.0)))
    step = ex.update(DT_US, nav((3.8, 0.1, 3.0), vel=(1.0, 0.0, 0.0)))
    assert step.reached == (0, 1) and step.action == "land"
    np.testing.assert_allclose(step.target_pos_W, [4.0, 0.0, 0.0])
    step = ex.update(2 * DT_US, nav((4.1, 0.1, 2.9)))
    np.testing.assert_allclose(step.target_pos_W, [4.0, 0.0, 0.0])  # fixed for the whole item
    # without a waypoint before it, a position-less landing descends where its item starts
    ex, _ = executor_for([MissionItem(0, REL, M.MAV_CMD_NAV_LAND, param4=math.nan)])
    ex.start(0, nav((3.8, 0.1, 3.0)))
    np.testing.assert_allclose(ex.update(DT_US, nav((3.8, 0.1, 3.0))).target_pos_W, [3.8, 0.1, 0.0])


def test_return_to_launch_climbs_flies_home_and_lands():
    items = [MissionItem(0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=80_000, y=30_000, z=-1.0),
             MissionItem(1, REL, M.MAV_CMD_NAV_RETURN_TO_LAUNCH)]
    ex, _ = executor_for(items, RTL_RETURN_ALT=3.0)
    steps, reached = fly(ex, SimNav((0, 0, 1.0)))
    rtl = [s for _, s in steps if s.current_seq == 1 and s.action != "done"]
    assert rtl[0].target_pos_W[2] == pytest.approx(3.0)  # climb first, where the item began
    assert rtl[0].target_pos_W[0] == pytest.approx(8.0, abs=0.6)
    assert any(np.allclose(s.target_pos_W, [0, 0, 3.0]) for s in rtl)
    assert rtl[-1].action == "land" and np.allclose(rtl[-1].target_pos_W, 0.0)
    assert [seq for seq, _ in reached] == [0, 1]


def test_autocontinue_zero_holds_at_the_item_until_the_current_item_is_changed():
    items = [MissionItem(0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, autocontinue=0, x=0, y=0, z=-2.0),
             MissionItem(1, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=10_000, y=0, z=-2.0)]
    ex, store = executor_for(items)
    here = nav((0, 0, 2.0))
    ex.start(0, here)
    assert ex.update(DT_US, here).reached == (0,)
    for k in range(2, 50):
        step = ex.update(k * DT_US, here)
        assert step.reached == () and step.current_seq == 0
    assert store.set_current(1)
    assert ex.update(60 * DT_US, here).current_seq == 1


def test_set_current_jumps_and_a_replaced_plan_restarts_at_item_0():
    ex, store = executor_for(five_items())
    here = nav((0, 0, 3.0))
    ex.start(0, here)
    store.set_current(3)
    assert ex.update(DT_US, here).current_seq == 3
    store.replace([it.with_seq(i) for i, it in enumerate(five_items()[1:4])])
    step = ex.update(2 * DT_US, here)
    assert step.current_seq == 0 and step.action == "fly"
    store.clear()
    step = ex.update(3 * DT_US, here)
    assert step.action == "done" and step.target_pos_W is None and not ex.has_mission()


def test_starting_a_completed_mission_restarts_it_from_item_0():
    ex, store = executor_for(five_items())
    fly(ex, SimNav())
    assert store.state == M.MISSION_STATE_COMPLETE
    ex.start(0, nav((0, 0, 0)))
    assert store.state == M.MISSION_STATE_ACTIVE
    assert ex.update(DT_US, nav((0, 0, 0))).current_seq == 0


def test_store_requires_items_numbered_in_order_and_tracks_the_state():
    store = MissionStore(max_items=3)
    assert store.state == M.MISSION_STATE_NO_MISSION
    with pytest.raises(ValueError):
        store.replace([five_items()[1]])
    with pytest.raises(ValueError):
        store.replace([it.with_seq(i) for i, it in enumerate(five_items())])
    store.replace(five_items()[:3])
    assert store.state == M.MISSION_STATE_NOT_STARTED and store.current_seq == 0
    assert not store.set_current(3) and store.set_current(2) and store.current_seq == 2


def test_mission_item_rounds_floats_to_float32_and_compares_nan_equal():
    a = MissionItem(0, REL, 16, param1=0.1, param4=math.nan, z=1.1)
    assert a.param1 == float(np.float32(0.1)) and a.z == float(np.float32(1.1))
    assert a == MissionItem(0, REL, 16, param1=0.1, param4=math.nan, z=1.1)
    assert a != MissionItem(0, REL, 16, param1=0.1, param4=0.0, z=1.1)
    assert MissionItem.from_msg(a.to_msg(1, 1)) == a


def test_do_items_take_any_frame_and_nav_items_need_a_position_frame():
    speed = MissionItem(0, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=3.0)
    assert validate_item(speed, M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_ACCEPTED
    assert validate_item(speed.with_seq(0), M.MAV_MISSION_TYPE_FENCE) == M.MAV_MISSION_ERROR  # type mismatch
    wp = MissionItem(0, M.MAV_FRAME_LOCAL_ENU, M.MAV_CMD_NAV_WAYPOINT)
    assert validate_item(wp, M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_UNSUPPORTED_FRAME
    for item in five_items():
        assert validate_item(item, M.MAV_MISSION_TYPE_MISSION) == M.MAV_MISSION_ACCEPTED


def test_without_a_nav_estimate_nothing_advances_and_the_last_step_is_repeated():
    ex, store = executor_for(five_items())
    ex.start(0, None)
    first = ex.update(DT_US, None)
    assert first.reached == () and first.current_seq == 0
    step = ex.update(2 * DT_US, nav((0, 0, 0)))
    again = ex.update(3 * DT_US, None)
    assert (again.action, again.current_seq, again.reached) == (step.action, step.current_seq, ())
    np.testing.assert_array_equal(again.target_pos_W, step.target_pos_W)
