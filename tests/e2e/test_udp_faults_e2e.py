"""A failure over UDP gives the flight JSON the same ``faults`` and outcome as in process, and the
``touchdown`` of the failsafe's landing (design.md §7.1, gcs_scripts/flight/udp_outcome.py).

The paper path, paper wind, EKF, seed 1, 12 s of it, a stuck left tilt 5 s into the path: in
process at path time 5 s, over UDP at plant time 45 s (the path starts at 40 s: take-off, move
and settle, on the 10 s start grid). Both are found, met with the actuator failsafe (land); the
commander's AUTO.LAND (over UDP; emulated in process) puts it down softly, at the same time
and speed (measured: path time 17.69 s, 0.46 m/s, both). SYS_STATUS, as a ground
station reads it, has the motor outputs and the propulsion unhealthy from the detection on.
"""

from __future__ import annotations

import json

import pytest
from pymavlink.dialects.v20 import common as M

from gcs_scripts import navig8
from gcs_scripts.flight import session

pytestmark = pytest.mark.e2e

PATH_START_S = 40.0
FAULT_PATH_S = 5.0
COMMON = ["paper", "--wind", "paper", "--seed", "1", "--duration", "12", "--no-plots"]


def fly(tmp_path, capsys, *extra) -> dict:
    out = tmp_path / f"fly{len(list(tmp_path.glob('*.json')))}.json"
    rc = navig8.main(["fly", *COMMON, "--json", str(out), *extra])
    stdout, err = capsys.readouterr()
    assert rc == 0 and out.exists(), (stdout, err)
    assert "Traceback" not in err, err
    return json.loads(out.read_text())


def test_a_stuck_tilt_over_udp_has_the_in_process_faults_and_outcome_and_a_soft_touchdown(
        tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    ip = fly(tmp_path, capsys, "--in-process", "--fault", f"servo:1=stuck@{FAULT_PATH_S:g}")
    health: list[tuple[int, int, int]] = []   # (vehicle ms, enabled, health) of each SYS_STATUS
    clock = {"ms": 0}

    def listen(msg):
        if getattr(msg, "time_boot_ms", None) is not None:
            clock["ms"] = int(msg.time_boot_ms)
        if msg.get_type() == "SYS_STATUS":
            health.append((clock["ms"], msg.onboard_control_sensors_enabled,
                           msg.onboard_control_sensors_health))

    real_run_case = session.run_case
    monkeypatch.setattr(session, "run_case", lambda *a, listeners=(), **k: real_run_case(
        *a, listeners=(*listeners, listen), **k))
    udp = fly(tmp_path, capsys, "--speed", "max", "--fault", f"servo:1=stuck@{PATH_START_S + FAULT_PATH_S:g}")
    assert udp["path_start_s"] == PATH_START_S, "the path start moved: the fault is not where meant"

    def key(faults):
        return [(f["unit"], f["instance"], f["type"], f["action"]) for f in faults]

    assert key(udp["faults"]) == key(ip["faults"]) == [
        ("servo", 1, "stuck", ip["faults"][0]["action"])]
    assert "COM_ACT_FAIL_ACT" in ip["faults"][0]["action"]
    assert udp["outcome"] == ip["outcome"] == "failsafe:actuator_failure"
    assert [(f["kind"], f["action"]) for f in udp["outcome_detail"]["failsafes"]] == [
        (f["kind"], f["action"]) for f in ip["outcome_detail"]["failsafes"]] == [("actuator_failure", "land")]
    f_udp, f_ip = udp["faults"][0], ip["faults"][0]
    assert f_udp["t_s"] == PATH_START_S + FAULT_PATH_S
    # found as fast over the wire as in process (the report arrives within a step or two)
    assert abs((f_udp["detected_t_s"] - f_udp["t_s"]) - (f_ip["detected_t_s"] - f_ip["t_s"])) <= 0.03
    # scored over the path flown up to the failsafe, as in process
    assert udp["sim_time_s"] > 0 and all(v == v for v in udp["rmse"].values())
    td = udp["touchdown"]
    assert td["t_s"] > f_udp["detected_t_s"] and -1.5 < td["vz_mps"] < 0.0, td
    # the in-process loop lands as the commander does (AUTO.LAND, the land detector, rotors off):
    # the same touchdown within a few steps (measured: 17.69 s, 0.46 m/s both)
    td_ip = ip["touchdown"]
    assert td["t_s"] - PATH_START_S == pytest.approx(td_ip["t_s"], abs=0.1), (td, td_ip)
    assert td["vz_mps"] == pytest.approx(td_ip["vz_mps"], abs=0.1), (td, td_ip)
    assert "diverged" not in udp["outcome_detail"]
    bits = M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | M.MAV_SYS_STATUS_SENSOR_PROPULSION
    armed_before = [(e, h) for t, e, h in health if t < f_udp["t_s"] * 1000 and e & bits]
    after = [(e, h) for t, e, h in health if f_udp["detected_t_s"] * 1000 + 100 < t < td["t_s"] * 1000]
    assert armed_before and after, (len(armed_before), len(after))
    assert any(h & M.MAV_SYS_STATUS_SENSOR_PROPULSION for _, h in armed_before)  # healthy before
    assert all(e & bits == bits and not h & bits for e, h in after)  # enabled, not healthy, after
    sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
               | M.MAV_SYS_STATUS_SENSOR_3D_MAG | M.MAV_SYS_STATUS_SENSOR_VISION_POSITION)
    assert all(h & sensors == sensors for _, h in after)   # no sensor blamed


def test_a_dead_main_rotor_over_udp_is_found_and_the_flight_terminated_as_in_process(
        tmp_path, monkeypatch, capsys):
    """design.md §5.4: a main rotor off is beyond the airframe; over the real processes it is
    found from its ESC telemetry, reported in PX4's words, and the commander terminates
    (COM_ACT_TERM = 1, default): the same fault, action and outcome as in process, and the fall
    recorded as the touchdown."""
    monkeypatch.chdir(tmp_path)
    ip = fly(tmp_path, capsys, "--in-process", "--fault", f"motor:1=off@{FAULT_PATH_S:g}")
    udp = fly(tmp_path, capsys, "--speed", "max", "--fault", f"motor:1=off@{PATH_START_S + FAULT_PATH_S:g}")
    assert udp["path_start_s"] == PATH_START_S

    def key(faults):
        return [(f["unit"], f["instance"], f["type"], f["action"]) for f in faults]

    assert key(udp["faults"]) == key(ip["faults"])
    assert [k[:3] for k in key(udp["faults"])] == [("motor", 1, "off")]
    assert "terminat" in udp["faults"][0]["action"]
    assert udp["outcome"] == ip["outcome"] == "failsafe:actuator_failure"
    # the first failsafe decides (over UDP the estimator's on the ground after the fall follows)
    first = [(fs[0]["kind"], fs[0]["action"]) for fs in (udp["outcome_detail"]["failsafes"],
                                                           ip["outcome_detail"]["failsafes"])]
    assert first == [("actuator_failure", "terminate")] * 2
    f_udp = udp["faults"][0]
    assert 0.0 < f_udp["detected_t_s"] - f_udp["t_s"] <= 0.3      # found from its ESC at once
    assert udp["touchdown"] is not None and udp["touchdown"]["t_s"] > f_udp["detected_t_s"]
