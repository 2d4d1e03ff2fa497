"""The autopilot process end to end: pymavlink as the ground station, real processes.

``python -m autopilot`` and ``python -m sitl`` run on free loopback ports at ``--speed max``,
each test with a private parameter values file in ``tmp_path`` (fixture ``start_pair`` in
conftest.py); every process is stopped however the test ends. The flight cards use
:mod:`gcs_scripts.client.vehicle`: one wait loop, timeouts in vehicle time, no sleeps.
"""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest
import yaml
from e2e_util import PAIR_SIM_TIMEOUT_S, AutopilotSitl, UdpPeer, start_module

from autopilot.mavlink.hil_codec import FIELDS_ACCEL, FIELDS_BARO, FIELDS_GYRO, FIELDS_MAG
from autopilot.model.geo import Home
from autopilot.model.sim_config import load_sim_config
from autopilot.navigation.mission_items import MissionItem
from autopilot.params.store import ParamStore, load_schema
from gcs_scripts.client.protocols import same_item
from gcs_scripts.client.vehicle import CommandFailed, Vehicle, mavlink, mode_name
from sitl.truthlog import read_truth_log

pytestmark = pytest.mark.e2e

#: Vehicle-time period of the test's offboard setpoints and fast GCS heartbeats [s].
STREAM_PERIOD_S = 0.05
HOVER_ALT_M = 2.0


# --- flight-card helpers ---------------------------------------------------------------------------
def wait_statustext(v: Vehicle, text: str, timeout_s: float = 10.0, since: int = 0) -> str:
    """Wait until a STATUSTEXT (from index ``since`` of ``v.statustexts``) contains ``text``."""

    def getter():
        v.pump()
        hits = [t for t in v.statustexts[since:] if text in t]
        return hits[0] if hits else None

    return v.wait(getter, lambda t: t is not None, timeout_s=timeout_s,
                  description=f"STATUSTEXT containing {text!r} (seen {v.statustexts[since:]})")


def wait_mode(v: Vehicle, name: str, timeout_s: float = 10.0) -> None:
    v.wait(lambda: v.latest("HEARTBEAT"), lambda hb: mode_name(hb.custom_mode) == name,
           timeout_s=timeout_s, description=f"mode {name}")


class SetpointStream:
    """Offboard position setpoints (NED) sent every STREAM_PERIOD_S of vehicle time while on."""

    def __init__(self, v: Vehicle, target_ned) -> None:
        self.v = v
        self.target = np.asarray(target_ned, dtype=float)
        self.sent = 0
        self._last = -math.inf
        self._on = False

    def _send(self) -> None:
        now = self.v.clock.now()
        if now - self._last >= STREAM_PERIOD_S:
            self._last = now
            self.v.send_position_target(0, self.target, (0, 0, 0), (0, 0, 0), 0.0)
            self.sent += 1

    def start(self) -> SetpointStream:
        if not self._on:
            self.v.pump_hooks.append(self._send)
            self._on = True
        return self

    def stop(self) -> None:
        if self._on:
            self.v.pump_hooks.remove(self._send)
            self._on = False


class FastGcsHeartbeat:
    """GCS HEARTBEATs every STREAM_PERIOD_S of vehicle time (the link is alive at any sim speed)."""

    def __init__(self, v: Vehicle) -> None:
        self.v = v
        self._last = -math.inf
        v.pump_hooks.append(self._send)

    def _send(self) -> None:
        now = self.v.clock.now()
        if now - self._last >= STREAM_PERIOD_S:
            self._last = now
            self.v.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def stop(self) -> None:
        self.v.pump_hooks.remove(self._send)
        self.v.send_heartbeats = False


def take_off(v: Vehicle, alt_m: float = HOVER_ALT_M) -> None:
    v.arm()
    v.takeoff(alt_m)
    v.wait_altitude(alt_m - 0.1, alt_m + 0.1, hold_s=1.0, timeout_s=30)


def land_and_disarm(v: Vehicle) -> None:
    v.land()
    v.wait_landed(timeout_s=60)
    v.wait_disarmed(timeout_s=30)


def home() -> Home:
    h = load_sim_config()["home"]
    return Home(float(h["lat_deg"]), float(h["lon_deg"]), float(h["alt_m"]))


def values_file(pair: AutopilotSitl) -> dict:
    return yaml.safe_load(pair.params_path.read_text()) or {}


# --- a shared pair for the tests that only read or are refused ------------------------------------
@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    # paced at 2x: these tests send a request and wait a few vehicle seconds for the answer;
    # at --speed max a connection left unread between tests would hold tens of vehicle
    # seconds of old telemetry, and reading through it would spend that budget
    pair = AutopilotSitl(tmp_path_factory.mktemp("shared") / "autopilot.yaml",
                         autopilot_args=("--speed", "2"), sitl_args=("--speed", "2"))
    with pair:
        v = pair.connect()
        try:
            yield pair, v
        finally:
            v.close()
            print(pair.tails())


def test_parameter_list_is_complete_indexed_and_arrives_without_loss(shared):
    pair, v = shared
    declared = load_schema()
    v.conn.mav.param_request_list_send(v.target_system, v.target_component)
    got: dict[int, object] = {}

    def getter():
        m = v.pump()
        if m is not None and m.get_type() == "PARAM_VALUE":
            got.setdefault(m.param_index, m)
        return len(got)

    v.wait(getter, lambda n: n >= len(declared), timeout_s=10, description="the whole list, asked once")
    assert sorted(got) == list(range(len(declared)))
    assert {m.param_count for m in got.values()} == {len(declared)}
    assert {m.param_id for m in got.values()} == set(declared)
    assert {m.param_type for m in got.values()} == {mavlink.MAV_PARAM_TYPE_REAL32}


def test_a_parameter_reads_by_name_and_by_index_to_its_own_and_to_any_component(shared):
    pair, v = shared
    declared = load_schema()
    name = "MPC_LAND_SPEED"
    index = ParamStore(declared, None, persist=False).index(name)
    by_name = v.get_param(name)
    assert by_name == pytest.approx(declared[name].default)
    for component in (v.target_component, mavlink.MAV_COMP_ID_ALL):
        v.conn.mav.param_request_read_send(v.target_system, component, b"", index)
        m = v.wait_message("PARAM_VALUE", condition=lambda m: m.param_index == index)
        assert m.param_id == name and m.param_value == pytest.approx(by_name)


def test_the_plants_ground_truth_is_forwarded_on_request_and_off_again(shared):
    pair, v = shared
    hsq = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
    v.set_message_interval(hsq, 20.0)  # SR_TRUTH is 0: off until asked
    m = v.wait_message("HIL_STATE_QUATERNION")
    est = v.wait_message("LOCAL_POSITION_NED")
    # parked at home: the truth (51.0784 N, 114.1340 W, params/sim.yaml) and the estimate agree
    assert abs(m.lat - 510784000) < 200 and abs(m.lon + 1141340000) < 300, (m.lat, m.lon)
    assert abs(sum(c * c for c in m.attitude_quaternion) - 1.0) < 1e-5
    assert abs(est.x) < 0.1 and abs(est.y) < 0.1 and m.time_usec > 0
    v.set_message_interval(hsq, 0.0)  # off again
    v.wait_vehicle_time(0.5, "the last forwarded truth in flight")
    last = v.messages["HIL_STATE_QUATERNION"].time_usec
    v.wait_vehicle_time(2.0, "no more forwarded truth")
    assert v.messages["HIL_STATE_QUATERNION"].time_usec == last


def test_bad_parameter_values_are_refused_and_nothing_changes(shared):
    pair, v = shared
    v.set_param("MPC_TKO_SPEED", 1.5)  # the values file now holds one accepted value
    before = pair.params_path.read_bytes()
    assert values_file(pair) == {"MPC_TKO_SPEED": 1.5}
    name = "MPC_LAND_SPEED"
    old = v.get_param(name)
    for bad in (100.0, 0.0, -1.0, math.nan, math.inf, -math.inf):
        n0 = len(v.statustexts)
        echoed = v.set_param(name, bad, check=False)
        assert echoed == old, f"{name} = {bad} was not refused"
        wait_statustext(v, name, since=n0)
        assert v.get_param(name) == old
    n0 = len(v.statustexts)
    v.conn.mav.param_set_send(v.target_system, v.target_component, b"NO_SUCH_PARAM", 1.0,
                              mavlink.MAV_PARAM_TYPE_REAL32)
    wait_statustext(v, "NO_SUCH_PARAM", since=n0)
    assert pair.params_path.read_bytes() == before
    assert "NO_SUCH_PARAM" not in v.fetch_all_params()


UNSUPPORTED_COMMANDS = [
    mavlink.MAV_CMD_DO_SET_SERVO,
    mavlink.MAV_CMD_DO_DIGICAM_CONTROL,
    mavlink.MAV_CMD_PREFLIGHT_CALIBRATION,
    mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
    mavlink.MAV_CMD_VIDEO_START_CAPTURE,
    mavlink.MAV_CMD_USER_1,
    12345,  # not a MAV_CMD at all
]


@pytest.mark.parametrize("form", ["COMMAND_LONG", "COMMAND_INT"])
def test_every_unknown_command_is_answered_unsupported(shared, form):
    pair, v = shared
    for cmd in UNSUPPORTED_COMMANDS:
        if form == "COMMAND_LONG":
            v.conn.mav.command_long_send(v.target_system, v.target_component, cmd, 0, 1, 0, 0, 0, 0, 0, 0)
        else:
            v.conn.mav.command_int_send(v.target_system, v.target_component, mavlink.MAV_FRAME_GLOBAL_INT,
                                        cmd, 0, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = v.wait_message("COMMAND_ACK", condition=lambda m, c=cmd: m.command == c)
        assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED, f"{form} {cmd}: result {ack.result}"
        assert (ack.target_system, ack.target_component) == (v.conn.mav.srcSystem, v.conn.mav.srcComponent)


# --- parameters: set, live effect, persistence --------------------------------------------------
def test_a_parameter_set_is_read_back_takes_effect_live_and_survives_a_restart(start_pair):
    pair = start_pair()
    v = pair.connect()
    assert v.set_param("MPC_LAND_SPEED", 1.2) == pytest.approx(1.2)
    assert v.get_param("MPC_LAND_SPEED") == pytest.approx(1.2)
    assert values_file(pair)["MPC_LAND_SPEED"] == pytest.approx(1.2)
    # live: the landing descends at the new speed (default 0.5 m/s)
    take_off(v, 4.0)
    v.land()
    peak = {"vz": 0.0}

    def getter():
        m = v.latest("LOCAL_POSITION_NED")
        if m is not None:
            peak["vz"] = max(peak["vz"], m.vz)
        return v.messages.get("EXTENDED_SYS_STATE")

    v.wait(getter, lambda m: m is not None and m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND,
           timeout_s=30, description="landed")
    assert peak["vz"] == pytest.approx(1.2, abs=0.15)
    v.wait_disarmed()
    # persistence: a new autopilot process reads the values file
    pair.stop_autopilot()
    v.close()
    pair.start_autopilot()
    v = pair.connect()
    assert v.get_param("MPC_LAND_SPEED") == pytest.approx(1.2)
    v.close()


# --- flights ----------------------------------------------------------------------------------------
def test_arm_takeoff_to_2m_hold_land_and_auto_disarm(start_pair):
    v = start_pair().connect()
    v.arm()
    v.takeoff(2.0)
    v.wait_altitude(1.9, 2.1, hold_s=4.0, timeout_s=20)
    assert v.mode == "LOITER"
    assert v.messages["EXTENDED_SYS_STATE"].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    v.change_mode("LAND")
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=10)
    v.close()


def test_offboard_refuses_entry_without_a_stream_then_hovers_and_steps_1m(start_pair):
    v = start_pair().connect()
    with pytest.raises(CommandFailed) as refused:
        v.command_long(mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0])
    assert refused.value.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    take_off(v)
    p0 = v.position_ned()
    hover = np.array([p0[0], p0[1], -HOVER_ALT_M])
    stream = SetpointStream(v, hover).start()
    v.wait_vehicle_time(0.5, "setpoint stream before OFFBOARD")
    v.change_mode("OFFBOARD")
    v.wait_position(hover, 0.1, hold_s=2.0, timeout_s=15)
    stream.target = hover + [1.0, 0.0, 0.0]
    v.wait_position(stream.target, 0.1, hold_s=2.0, timeout_s=15)
    assert v.mode == "OFFBOARD"
    stream.stop()
    v.change_mode("LAND")
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=10)
    v.close()


def test_a_mission_is_uploaded_flown_downloaded_and_cleared(start_pair):
    v = start_pair().connect()
    h = home()
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT

    def item(seq, cmd, north, east, alt, p1=0.0, p2=0.0):
        lat, lon, _ = h.to_global(north, east, 0.0)
        return MissionItem(seq, rel, cmd, 0, 1, p1, p2, 0.0, math.nan,
                           round(lat * 1e7), round(lon * 1e7), alt)

    items = [item(0, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 2.0),
             item(1, mavlink.MAV_CMD_NAV_WAYPOINT, 2.0, 0.0, 2.0, p2=0.3),
             item(2, mavlink.MAV_CMD_NAV_WAYPOINT, 2.0, 2.0, 2.5, p2=0.3),
             item(3, mavlink.MAV_CMD_NAV_LAND, 2.0, 2.0, 0.0)]
    v.upload_mission(items)
    down = v.download_mission()
    assert len(down) == len(items) and all(same_item(a, b) for a, b in zip(items, down))
    reached: list[int] = []
    v.listeners.append(lambda m: m.get_type() == "MISSION_ITEM_REACHED" and reached.append(m.seq))
    v.change_mode("MISSION")
    v.arm()
    v.wait(lambda: v.latest("HEARTBEAT"), lambda hb: not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
           timeout_s=90, description="mission flown, landed and disarmed")
    assert sorted(set(reached)) == [0, 1, 2, 3], f"MISSION_ITEM_REACHED seqs {reached}"
    assert np.linalg.norm(v.position_ned()[:2] - [2.0, 2.0]) < 0.5
    assert all(same_item(a, b) for a, b in zip(items, v.download_mission()))
    v.conn.mav.mission_clear_all_send(v.target_system, v.target_component, 0)
    ack = v.wait_message("MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert v.download_mission() == []
    v.close()


# --- failsafes ------------------------------------------------------------------------------------
def test_gcs_heartbeat_loss_fires_the_configured_action(start_pair):
    # --speed 1: the GCS timeout is not stretched by a speed hint; the test's heartbeats go
    # out per vehicle time, as this process reads it, so they are on time at any real speed
    # until they stop; the plant paced at 2x, as for the offboard stream below: at --speed max
    # the 2 s timeout was ~0.1 s of wall time, which a loaded machine keeping this process off
    # the CPU exceeded with the heartbeats live (the loop got faster)
    pair = start_pair({"COM_DL_LOSS_T": 2.0, "NAV_DLL_ACT": 3}, autopilot_args=["--speed", "1"],
                      sitl_args=["--speed", "2"])
    v = pair.connect()
    beats = FastGcsHeartbeat(v)
    take_off(v)
    v.wait_vehicle_time(3.0, "GCS link alive for longer than COM_DL_LOSS_T")
    assert v.mode == "LOITER"
    n0 = len(v.statustexts)
    beats.stop()
    wait_statustext(v, "Ground station link lost", since=n0, timeout_s=10)
    wait_mode(v, "LAND")
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=10)
    v.close()


def test_offboard_setpoint_loss_fires_the_configured_action(start_pair):
    # --speed 1 (the timeout is not stretched by a speed hint) and a vehicle-time stream, as for
    # the GCS link above; the plant paced at 2x: the stream follows the vehicle clock as this
    # process reads it, and at --speed max the 0.5 s timeout is 25 ms of wall time, which a
    # loaded machine keeping this process off the CPU exceeded with the stream live
    pair = start_pair({"COM_OF_LOSS_T": 0.5, "COM_OBL_ACT": 3}, autopilot_args=["--speed", "1"],
                      sitl_args=["--speed", "2"])
    v = pair.connect()
    take_off(v)
    p0 = v.position_ned()
    stream = SetpointStream(v, [p0[0], p0[1], -HOVER_ALT_M]).start()
    v.wait_vehicle_time(0.3, "setpoint stream before OFFBOARD")
    v.change_mode("OFFBOARD")
    v.wait_vehicle_time(2.0, "offboard hover with a live stream, for four times the timeout")
    assert v.mode == "OFFBOARD"
    n0 = len(v.statustexts)
    stream.stop()
    wait_statustext(v, "Offboard setpoints lost", since=n0, timeout_s=5)
    wait_mode(v, "LAND")
    v.wait_landed(timeout_s=30)
    v.wait_disarmed(timeout_s=10)
    v.close()


#: Wall seconds within which a lost simulator link is acted on (the link timeout is 1.5 s wall;
#: the rest is a loaded machine's margin, not a performance figure).
SIM_LOSS_WALL_BOUND_S = 15.0


def wait_heartbeat_wall(v: Vehicle, predicate, timeout_s: float, description: str):
    """The first autopilot HEARTBEAT passing ``predicate`` within ``timeout_s`` wall seconds:
    with the plant gone there is no vehicle time to count a timeout in."""
    deadline = time.monotonic() + timeout_s
    seen = None
    while time.monotonic() < deadline:
        msg = v.pump()
        if msg is not None and msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == v.target_system:
            seen = msg
            if predicate(msg):
                return msg
    raise AssertionError(f"no HEARTBEAT with {description} within {timeout_s} s wall (last: {seen}, "
                         f"texts: {v.statustexts[-8:]})")


def _armed(hb) -> bool:
    return bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def test_simulator_link_loss_is_reported_without_a_hang_and_a_restarted_plant_reinitialises(start_pair):
    pair = start_pair()
    v = pair.connect()
    take_off(v)
    n0 = len(v.statustexts)
    pair.stop_plant()
    # the default COM_SIM_LOSS_ACT (4, disarm) runs with no sensor frame arriving (design.md §6.3)
    wait_heartbeat_wall(v, lambda hb: not _armed(hb), SIM_LOSS_WALL_BOUND_S, "the vehicle disarmed")
    wait_statustext(v, "Simulator link lost", since=n0, timeout_s=10 + PAIR_SIM_TIMEOUT_S / 50)
    assert any("Failsafe: Simulator link lost - disarm" in t for t in v.statustexts[n0:]), v.statustexts[n0:]
    assert pair.autopilot.popen.poll() is None
    v.wait_message("HEARTBEAT", timeout_s=5)  # still heard (wall-clock heartbeat)
    assert v.get_param("MPC_LAND_SPEED") == pytest.approx(0.5)  # still served
    n1 = len(v.statustexts)
    pair.start_plant()
    wait_statustext(v, "Simulator restarted", since=n1, timeout_s=10)
    v.wait_disarmed(timeout_s=10)
    v.wait_landed(timeout_s=20)
    take_off(v)  # the new flight starts from a clean state
    land_and_disarm(v)
    assert pair.autopilot.popen.poll() is None
    v.close()


@pytest.mark.parametrize("action", [4, 3], ids=["disarm", "land"])
def test_a_plant_killed_while_hovering_fires_com_sim_loss_act_on_the_wall_clock(start_pair, action):
    """kill -9 of the plant at 2 m: no sensor frame will ever come to run a failsafe step, yet
    COM_SIM_LOSS_ACT is applied and HEARTBEAT / SYS_STATUS say so (design.md §6.3)."""
    pair = start_pair({"COM_SIM_LOSS_ACT": action})
    v = pair.connect()
    take_off(v)
    n0 = len(v.statustexts)
    pair.sitl.signal(signal.SIGKILL)
    pair.sitl.popen.wait(10)
    if action == 4:
        hb = wait_heartbeat_wall(v, lambda hb: not _armed(hb), SIM_LOSS_WALL_BOUND_S, "the vehicle disarmed")
        assert hb.system_status == mavlink.MAV_STATE_CRITICAL
        texts = ("Failsafe: Simulator link lost - disarm", "Disarmed (failsafe)")
    else:
        hb = wait_heartbeat_wall(v, lambda hb: mode_name(hb.custom_mode) == "LAND", SIM_LOSS_WALL_BOUND_S,
                                 "mode LAND")
        assert _armed(hb) and hb.system_status == mavlink.MAV_STATE_EMERGENCY  # no sensor data
        texts = ("Failsafe: Simulator link lost - land",)
    for text in texts:
        wait_statustext(v, text, since=n0, timeout_s=5)
    sensors = mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        msg = v.pump()
        if msg is not None and msg.get_type() == "SYS_STATUS" \
                and not msg.onboard_control_sensors_health & sensors:
            break
    else:
        last = v.messages.get("SYS_STATUS")
        raise AssertionError(f"no SYS_STATUS with the sensors unhealthy (last: {last})")
    assert pair.autopilot.popen.poll() is None
    v.close()


def test_estimator_failure_when_the_position_fix_disappears_fires_the_configured_action(start_pair):
    pair = start_pair({"COM_EKF_ACT": 3}, relay=True)
    v = pair.connect()
    take_off(v)
    n0 = len(v.statustexts)
    pair.relay.drop = {"VISION_POSITION_ESTIMATE"}
    wait_statustext(v, "Estimator failure", since=n0, timeout_s=5)
    # the estimator's own reason comes first (the failsafe waits COM_EKF_FAIL_T): a starved fix
    texts = v.statustexts[n0:]
    assert any(t.startswith("Estimator unhealthy: fix starved") for t in texts), texts
    wait_mode(v, "LAND")
    v.wait_landed(timeout_s=40)
    v.wait_disarmed(timeout_s=10)
    assert pair.relay.dropped > 0
    v.close()


def test_geofence_breach_fires_the_configured_action(start_pair, tmp_path):
    truth_log = tmp_path / "truth.csv"
    pair = start_pair({"GF_MAX_HOR_DIST": 3.0, "GF_ACTION": 2}, sitl_args=["--truth-log", str(truth_log)])
    v = pair.connect()
    take_off(v)
    stream = SetpointStream(v, [0.0, 0.0, -HOVER_ALT_M]).start()
    v.wait_vehicle_time(0.5, "setpoint stream before OFFBOARD")
    v.change_mode("OFFBOARD")
    n0 = len(v.statustexts)
    stream.target = np.array([6.0, 0.0, -HOVER_ALT_M])
    wait_statustext(v, "Geofence breached", since=n0, timeout_s=15)
    stream.stop()
    wait_mode(v, "RTL")
    v.wait_landed(timeout_s=60)
    v.wait_disarmed(timeout_s=10)
    est_ned = v.position_ned()
    v.close()
    pair.stop()  # closes the truth log
    # returned home, on the plant's truth; and the estimate, parked, agrees with it (it drifted
    # 0.4-0.85 m off after the touchdown while the accelerometer was an end-of-step sample)
    final_W = read_truth_log(truth_log).pos_W[-1]
    assert np.linalg.norm(final_W[:2]) < 0.5 and abs(final_W[2]) < 0.05, final_W
    est_W = np.array([est_ned[0], -est_ned[1], -est_ned[2]])
    assert np.linalg.norm(est_W - final_W) < 0.05, (est_W, final_W)


# --- the simulator link, with the test as the plant -------------------------------------------------
def _hil_sensor(time_us: int) -> mavlink.MAVLink_hil_sensor_message:
    fields = FIELDS_ACCEL | FIELDS_GYRO | FIELDS_MAG | FIELDS_BARO
    return mavlink.MAVLink_hil_sensor_message(time_us, 0.0, 0.0, -9.80665, 0.0, 0.0, 0.0, 0.2, 0.0, 0.5,
                                              887.0, math.nan, 1111.0, 8.0, fields, 0)


def test_each_hil_sensor_gets_exactly_one_lockstep_actuator_answer(tmp_path):
    params = tmp_path / "autopilot.yaml"
    params.write_text("{}\n")
    with UdpPeer() as plant, start_module("autopilot", [
            "--sim-port", "0", "--gcs", "none", "--api", "none", "--gcs-bind", "0", "--api-bind", "0",
            "--params", str(params), "--speed", "max"]) as ap:
        port = int(ap.wait_for_line(r"simulator link: listening on udp \S+:(\d+)").group(1))
        addr = ("127.0.0.1", port)
        plant.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID,
                                                     0, 0, 0, 3), addr)
        plant.wait_for("HEARTBEAT", timeout_s=10)
        answers: list[int] = []

        def drain(timeout_s: float) -> None:
            while (got := plant.recv(timeout_s)) is not None:
                m = got[0]
                if m.get_type() == "HIL_ACTUATOR_CONTROLS":
                    assert m.flags & 1, "lockstep flag missing"
                    answers.append(m.time_usec)

        t_us = [10_000 * (k + 1) for k in range(200)]
        for t in t_us[:100]:  # lockstep: one sample, wait for its answer
            plant.send(_hil_sensor(t), addr)
            m, _ = plant.wait_for("HIL_ACTUATOR_CONTROLS", timeout_s=5)
            assert m.time_usec == t and m.flags & 1
            answers.append(m.time_usec)
        for t in t_us[100:]:  # a burst: still one answer each, in order
            plant.send(_hil_sensor(t), addr)
        drain(0.5)
        assert answers == t_us
        assert ap.popen.poll() is None
