"""A failure over UDP gives the flight JSON the same ``faults`` and outcome as in process, and the
``touchdown`` of the failsafe's landing (design.md §7.1, gcs_scripts/flight/udp_outcome.py).

The paper path, paper wind, EKF, seed 1, 12 s of it, a stuck left tilt 5 s into the path: in
process at path time 5 s, over UDP at plant time 45 s (the path starts at 40 s: take-off, move
and settle, on the 10 s start grid). Both are found, met with the actuator failsafe (land); the
UDP vehicle's AUTO.LAND puts it down softly (measured: 0.46 m/s).
"""

from __future__ import annotations

import json

import pytest

from gcs_scripts import navig8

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
    assert "diverged" not in udp["outcome_detail"]
