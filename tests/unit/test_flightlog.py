"""Flight logs as ULog (design.md §6.4): what the logger writes, pyulog reads back exactly.

Round trips through pyulog (the reader PX4's tools use: ``ULog``, ``ulog_info``, ``ulog2csv``):
formats and data equal to what was logged (NED/FRD sign flips, float32), parameters and their
changes, STATUSTEXTs as logged strings, one file per armed flight, the directory bounded
oldest-first, and no error ever raised into the loop.
"""

from __future__ import annotations

import csv
import math
import types

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from pyulog import ULog
from pyulog.info import show_info
from pyulog.ulog2csv import convert_ulog2csv

from autopilot.commander.modes import FlightMode
from autopilot.commander.status import VehicleOutput
from autopilot.core import CoreOutput
from autopilot.estimation.ekf import EkfStatus
from autopilot.flightlog import ulog
from autopilot.flightlog.logger import CHUNK_BYTES, FlightLogger
from autopilot.flightlog.store import LogDirectory, log_name
from autopilot.flightlog.topics import TOPICS
from autopilot.model.datatypes import (
    ActuatorCommand,
    ActuatorSample,
    ActuatorState,
    BaroSample,
    ImuSample,
    MagSample,
    NavState,
    PositionFix,
    Reference,
    SensorFrame,
)
from autopilot.params.store import ParamStore

T0 = 20_000_000  # vehicle time at arming [µs]
DT = 10_000
UTC0 = 1_766_370_000.0  # 2025-12-22 ...


def _params() -> ParamStore:
    return ParamStore.load(values_path=None, persist=False)


def _frame(t, k):
    return SensorFrame(
        time_us=t,
        imu=ImuSample(t, np.array([0.01 * k, 0.02, -0.03]), np.array([0.1, -0.2, 9.81])),
        mag=MagSample(t, np.array([0.2, 0.01 * k, 0.4])) if k % 2 == 0 else None,
        baro=BaroSample(t, 1.5 + k * 1e-3, 1000.0) if k % 5 == 0 else None,
        fix=PositionFix(t - 20_000, np.array([1.0, 2.0, 3.0 + k]), np.full(3, 1e-4)) if k % 4 == 0 else None,
        gps=None,
        truth=None,
        actuators=ActuatorSample(t, ActuatorState(4800.0, 100.0, 4800.0, 0.0, 0.0, 1e-3 * k, -2e-3, 0.0)),
    )


def _nav(t, k):
    return NavState(time_us=t, pos_W=np.array([1.0, 2.0 + k, 3.0]), vel_W=np.array([0.1, 0.2, 0.3]),
                    q_WB=np.array([0.9, 0.1, 0.2, 0.3]) / np.linalg.norm([0.9, 0.1, 0.2, 0.3]),
                    euler=(0.1, 0.2, 0.3), omega_B=np.array([0.01, 0.02, 0.03]),
                    accel_W=np.array([0.0, 0.5, -0.5]), gyro_bias=np.array([1e-3, 2e-3, 3e-3]),
                    accel_bias=np.array([0.01, 0.02, 0.03]))


def _vout(t, armed, ref=True):
    r = Reference(pos_W=np.array([0.0, 1.0, 2.0]), vel_W=np.array([0.0, 0.5, 1.0]),
                  acc_W=np.zeros(3), theta=0.05, psi=0.4) if ref and armed else None
    return VehicleOutput(t, armed, r, FlightMode.LOITER, FlightMode.LOITER, not armed,
                         mavlink.MAV_LANDED_STATE_IN_AIR if armed else mavlink.MAV_LANDED_STATE_ON_GROUND,
                         (), True, (), False, ())


def _out(t, armed):
    ctl = types.SimpleNamespace(phi_d=0.01, theta_d=0.02, v_ad=0.3, delta_tau=(0.1, 0.2, 0.3),
                                delta_force=(1.0, 2.0), demand=np.arange(5.0), saturated=False)
    return CoreOutput(cmd=ActuatorCommand(t, 0.5, 0.1, 0.5, 0.0, 0.0, armed), nav=None,
                      control=ctl if armed else None, aligned=True)


STATUS = EkfStatus(False, False, False, False, "", np.arange(15.0) * 1e-3, 0.5, 0.25)


def _fly(logger, steps, t0=T0, k0=0, disarm=True):
    """``steps`` armed steps, then (``disarm``) one disarmed step."""
    t = t0
    for k in range(k0, k0 + steps):
        logger.step(_frame(t, k), _nav(t, k), _vout(t, True), _out(t, True), STATUS)
        t += DT
    if disarm:
        logger.step(_frame(t, 0), _nav(t, 0), _vout(t, False), _out(t, False), STATUS)
    return t


def _logger(tmp_path, params=None, reports=None, clock=lambda: UTC0):
    reports = [] if reports is None else reports
    return FlightLogger(tmp_path / "logs", params or _params(), reports.append, info={"ver_sw": "test"},
                        clock=clock)


def test_a_disarmed_vehicle_writes_no_log(tmp_path):
    lg = _logger(tmp_path)
    for k in range(50):
        lg.step(_frame(k * DT, k), _nav(k * DT, k), _vout(k * DT, False), _out(k * DT, False), STATUS)
    assert not (tmp_path / "logs").exists() and lg.flights == 0


def test_one_armed_flight_is_one_ulog_file_that_pyulog_reads_with_every_topic(tmp_path):
    lg = _logger(tmp_path)
    _fly(lg, 300)
    files = sorted((tmp_path / "logs").glob("*.ulg"))
    assert [f.name for f in files] == [log_name(1, UTC0)]
    log = ULog(str(files[0]))
    assert log.start_timestamp == T0
    assert log.msg_info_dict["sys_name"] == "Navig8" and log.msg_info_dict["ver_sw"] == "test"
    names = {d.name for d in log.data_list}
    assert names == {t.name for t in TOPICS} - {"vehicle_gps_position"}  # no GPS in these frames
    assert not log.file_corruption
    sc = log.get_dataset("sensor_combined")
    assert len(sc.data["timestamp"]) == 301  # arming step to disarming step, both included
    bp = log.get_dataset("navig8_blade_pitch").data  # the measured pitch, every actuator sample
    assert len(bp["timestamp"]) == 301 and bp["dbeta[0]"][10] == pytest.approx(1e-2) and bp["dbeta[1]"][0] < 0
    assert np.all(np.diff(sc.data["timestamp"]) == DT)


def _high_rate() -> ParamStore:
    p = _params()
    p.set("SDLOG_HIGH_RATE", 1)
    return p


def test_in_flight_the_estimate_is_logged_at_50_hz_and_the_imu_and_actuators_every_step(tmp_path):
    lg = _logger(tmp_path)
    _fly(lg, 100)
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    for name in ("sensor_combined", "actuator_outputs"):
        assert np.all(np.diff(log.get_dataset(name).data["timestamp"]) == DT), name
    for name in ("vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity",
                 "trajectory_setpoint", "vehicle_attitude_setpoint", "navig8_control"):
        ts = log.get_dataset(name).data["timestamp"]
        assert np.all(np.diff(ts[:-1]) == 2 * DT) and ts[0] == T0, name  # the last: the disarming step


def test_sdlog_high_rate_logs_everything_every_step(tmp_path):
    lg = _logger(tmp_path, _high_rate())
    _fly(lg, 100)
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    for name in ("vehicle_local_position", "navig8_control", "trajectory_setpoint"):
        assert np.all(np.diff(log.get_dataset(name).data["timestamp"]) == DT), name


def test_values_are_logged_in_ned_and_frd_as_float32(tmp_path):
    lg = _logger(tmp_path, _high_rate())
    _fly(lg, 10)
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    k = 3
    lp = log.get_dataset("vehicle_local_position").data
    nav = _nav(0, k)
    assert (lp["x"][k], lp["y"][k], lp["z"][k]) == pytest.approx(
        (nav.pos_W[0], -nav.pos_W[1], -nav.pos_W[2]), rel=1e-7)
    assert lp["heading"][k] == pytest.approx(-0.3, rel=1e-7)
    att = log.get_dataset("vehicle_attitude").data
    q = nav.q_WB
    assert [att[f"q[{i}]"][k] for i in range(4)] == pytest.approx([q[0], q[1], -q[2], -q[3]], rel=1e-6)
    sc = log.get_dataset("sensor_combined").data
    assert (sc["gyro_rad[0]"][k], sc["gyro_rad[1]"][k], sc["gyro_rad[2]"][k]) == pytest.approx(
        (0.03, -0.02, 0.03), rel=1e-6)
    sp = log.get_dataset("trajectory_setpoint").data
    assert (sp["position[1]"][0], sp["position[2]"][0], sp["yaw"][0], sp["pitch"][0]) == pytest.approx(
        (-1.0, -2.0, -0.4, -0.05), rel=1e-6)
    act = log.get_dataset("actuator_outputs").data
    assert act["noutputs"][0] == 8 and act["output[0]"][0] == pytest.approx(0.5) and act["armed"][0] == 1
    assert act["armed"][-1] == 0  # the disarming step
    fix = log.get_dataset("vehicle_visual_odometry").data
    assert fix["timestamp"][0] == T0 - 20_000  # the fix's measurement time
    est = log.get_dataset("estimator_status").data
    assert est["variances[14]"][0] == pytest.approx(0.014) and est["healthy"][0] == 1
    assert len(est["timestamp"]) == 2  # 10 Hz: 11 steps of 10 ms, 0 and 100 ms
    st = log.get_dataset("vehicle_status").data
    assert list(st["arming_state"]) == [2, 1] and st["custom_mode"][0] == FlightMode.LOITER.custom_mode


def test_parameters_changes_and_statustexts_round_trip(tmp_path):
    params = _params()
    lg = _logger(tmp_path, params)
    t = T0
    lg.outgoing([(None, mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"Armed"))])
    t = _fly(lg, 5, t, disarm=False)
    params.set("MPC_TKO_SPEED", 1.25)
    lg.outgoing([(("127.0.0.1", 1), mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING,
                                                                        b"Failsafe: something"))])
    t = _fly(lg, 5, t, disarm=False)
    lg.outgoing([(None, mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"Disarmed"))])
    _fly(lg, 0, t)
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    assert set(log.initial_parameters) == set(params.names())
    assert log.initial_parameters["MPC_TKO_SPEED"] == pytest.approx(_params()["MPC_TKO_SPEED"])
    assert isinstance(log.initial_parameters["SDLOG_MODE"], int)  # integer parameters as int32_t
    assert [(n, pytest.approx(v)) for _, n, v in log.changed_parameters] == [("MPC_TKO_SPEED", 1.25)]
    assert log.changed_parameters[0][0] == T0 + 4 * DT  # after the data of the steps before it
    msgs = [(m.log_level_str(), m.message, m.timestamp) for m in log.logged_messages]
    assert msgs == [("INFO", "Armed", T0), ("WARNING", "Failsafe: something", T0 + 5 * DT),
                    ("INFO", "Disarmed", T0 + 10 * DT)]


def test_ulog_info_and_ulog2csv_show_the_logged_data(tmp_path, capsys):
    lg = _logger(tmp_path, _high_rate())
    _fly(lg, 20)
    path = next((tmp_path / "logs").glob("*.ulg"))
    show_info(ULog(str(path)), verbose=False)
    text = capsys.readouterr().out
    assert "sys_name: Navig8" in text and "vehicle_local_position" in text
    (tmp_path / "csv").mkdir()
    convert_ulog2csv(str(path), "vehicle_local_position", str(tmp_path / "csv"), ",", None, None)
    rows = list(csv.DictReader(next((tmp_path / "csv").glob("*vehicle_local_position_0.csv")).open()))
    assert len(rows) == 21
    assert float(rows[4]["y"]) == pytest.approx(-(2.0 + 4), rel=1e-6)
    assert int(rows[4]["timestamp"]) == T0 + 4 * DT


def test_every_armed_flight_gets_its_own_file_numbered_in_order(tmp_path):
    clock = iter([UTC0, UTC0 + 60, UTC0 + 120])
    lg = _logger(tmp_path, clock=lambda: next(clock))
    t = T0
    for _ in range(3):
        t = _fly(lg, 20, t) + DT
        for _ in range(5):  # disarmed between flights
            lg.step(_frame(t, 0), _nav(t, 0), _vout(t, False), _out(t, False), STATUS)
            t += DT
    entries = LogDirectory(tmp_path / "logs").entries()
    assert [e.seq for e in entries] == [1, 2, 3]
    assert [e.time_utc for e in entries] == [int(UTC0), int(UTC0) + 60, int(UTC0) + 120]
    assert all(ULog(str(e.path)).get_dataset("sensor_combined") is not None for e in entries)


def test_the_directory_keeps_at_most_sdlog_files_max_logs_deleting_the_oldest(tmp_path):
    params = _params()
    params.set("SDLOG_FILES_MAX", 2)
    lg = _logger(tmp_path, params)
    t = T0
    for _ in range(4):
        t = _fly(lg, 5, t) + DT
    assert [e.seq for e in LogDirectory(tmp_path / "logs").entries()] == [3, 4]


def test_the_directory_size_budget_deletes_old_logs_and_caps_a_long_flight(tmp_path):
    params = _params()
    params.set("SDLOG_DIR_MB", 1.0)
    reports = []
    lg = _logger(tmp_path, params, reports)
    t = _fly(lg, 100) + DT
    (tmp_path / "logs" / log_name(1, UTC0)).write_bytes(bytes(600_000))  # an old log over half the budget
    t = _fly(lg, 4000, t, disarm=False)  # ~1.5 MB of data: stops at half the budget
    assert reports == [f"Log size limit reached (SDLOG_DIR_MB): {log_name(2, UTC0)} stopped"]
    assert not lg.active
    _fly(lg, 100, t + DT, disarm=False)  # still this flight: no new log
    assert not lg.active
    entries = LogDirectory(tmp_path / "logs").entries()
    assert [e.seq for e in entries] == [2]  # the old one went to make room
    assert 512 * 1024 <= entries[0].size < 512 * 1024 + 2 * CHUNK_BYTES
    log = ULog(str(entries[0].path))
    assert log.logged_messages[-1].message == "Log size limit reached: logging stopped"


def test_sdlog_mode_minus_one_logs_nothing(tmp_path):
    params = _params()
    params.set("SDLOG_MODE", -1)
    lg = _logger(tmp_path, params)
    _fly(lg, 20)
    assert lg.flights == 0 and not (tmp_path / "logs").exists()


def test_an_io_error_is_reported_once_and_logging_stops_without_raising(tmp_path):
    (tmp_path / "logs").write_text("a file where the directory should be")
    reports = []
    lg = _logger(tmp_path, reports=reports)
    t = _fly(lg, 20) + DT
    _fly(lg, 20, t)
    assert len(reports) == 1 and reports[0].startswith("Logging stopped:") and lg.failed


def test_a_write_error_mid_flight_stops_logging_once(tmp_path):
    reports = []
    lg = _logger(tmp_path, reports=reports)
    t = _fly(lg, 10, disarm=False)

    class Broken:
        def write(self, data):
            raise OSError(28, "No space left on device")

        def close(self):
            pass

    lg._file = Broken()
    t = _fly(lg, 3000, t)
    assert reports == [f"Logging stopped: {log_name(1, UTC0)}: No space left on device"]
    assert not lg.active and lg.failed


def test_a_value_beyond_float32_loses_that_step_not_the_log(tmp_path):
    lg = _logger(tmp_path, _high_rate())
    t = _fly(lg, 5, disarm=False)
    nav = _nav(t, 0)
    bad = NavState(t, np.array([1e300, 0, 0]), nav.vel_W, nav.q_WB, nav.euler, nav.omega_B, nav.accel_W,
                   nav.gyro_bias, nav.accel_bias)
    lg.step(_frame(t, 0), bad, _vout(t, True), _out(t, True), STATUS)
    _fly(lg, 5, t + DT)
    assert lg.unpackable_steps == 1 and not lg.failed
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    assert len(log.get_dataset("vehicle_local_position").data["x"]) == 11
    assert all(math.isfinite(x) for x in log.get_dataset("vehicle_local_position").data["x"])


def test_close_finishes_the_open_log(tmp_path):
    lg = _logger(tmp_path)
    _fly(lg, 50, disarm=False)
    lg.close()
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    assert len(log.get_dataset("sensor_combined").data["timestamp"]) == 50


def test_ulog_messages_refuse_what_the_format_cannot_hold():
    with pytest.raises(ValueError):
        ulog.info("x" * 300, "v")
    with pytest.raises(ValueError):
        ulog.Topic("bad", (("float128", "x", 0),))
    assert ulog.file_header(5)[:7] == b"ULog\x01\x12\x35" and len(ulog.file_header(5)) == 16
    assert len(ulog.flag_bits()) == 3 + 40


def test_a_chunked_statustext_is_logged_as_one_string(tmp_path):
    from autopilot.mavlink.heartbeat import statustext

    lg = _logger(tmp_path)
    text = "Failsafe: " + "x" * 95  # 105 characters: three chunks
    t = _fly(lg, 2, disarm=False)
    lg.outgoing([(None, m) for m in statustext(text, mavlink.MAV_SEVERITY_CRITICAL, msg_id=7)])
    _fly(lg, 2, t)
    log = ULog(str(next((tmp_path / "logs").glob("*.ulg"))))
    assert [(m.log_level_str(), m.message) for m in log.logged_messages] == [("CRITICAL", text)]


def test_statustexts_sent_while_no_step_runs_are_bounded(tmp_path):
    from autopilot.flightlog.logger import MAX_PENDING_TEXTS

    lg = _logger(tmp_path)
    for _ in range(10_000):  # e.g. refusals of a flood, the plant absent: no step clears them
        lg.outgoing([(None, mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_ERROR, b"refused"))])
    assert len(lg._pending) == MAX_PENDING_TEXTS


def test_a_queued_step_logs_the_reference_as_it_was_at_that_step(tmp_path):
    lg = _logger(tmp_path, _high_rate())
    t = T0
    held = np.array([0.0, 1.0, 2.0])  # an array its producer keeps and changes later
    for k in range(10):
        vo = _vout(t, True)
        vo = VehicleOutput(t, True, Reference(pos_W=held, vel_W=np.zeros(3), acc_W=np.zeros(3)), vo.mode,
                           vo.intended_mode, False, vo.landed_state, (), True, (), False, ())
        lg.step(_frame(t, k), _nav(t, k), vo, _out(t, True), STATUS)
        held[0] += 1.0  # in place, after the step
        t += DT
    _fly(lg, 0, t)
    sp = ULog(str(next((tmp_path / "logs").glob("*.ulg")))).get_dataset("trajectory_setpoint").data
    assert list(sp["position[0]"]) == [float(k) for k in range(10)]
