"""Blade pitch in the records (design.md §3.8, §7.1): the truth log's pitch columns (and a log
from before them), the flight record, and the flight JSON's ``blade_pitch``."""

import math

import numpy as np
import pytest

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorState, TruthState
from gcs_scripts.analysis.flight_record import FlightRecord, read_csv, write_csv
from gcs_scripts.flight.session import blade_pitch_summary
from sitl.truthlog import COLUMNS_FIXED_PITCH, TruthLog, read_truth_log

AF = Airframe.from_yaml()


def _truth(t_us):
    z = np.zeros(3)
    return TruthState(t_us, z, z, np.array([1.0, 0, 0, 0]), z, z)


def test_truth_log_carries_the_pitch_and_reads_an_older_log_as_nominal(tmp_path):
    p = tmp_path / "t.csv"
    with TruthLog(p) as log:
        for k in range(3):
            log.write(_truth(k * 10_000), ActuatorState(1.0, 2.0, 3.0, 0.1, 0.2, 0.01 * k, -0.02, 0.03),
                      np.zeros(3), np.zeros(3))
    tr = read_truth_log(p)
    assert tr.pitch.tolist() == [[0.0, -0.02, 0.03], [0.01, -0.02, 0.03], [0.02, -0.02, 0.03]]
    old = tmp_path / "old.csv"
    rows = p.read_text().splitlines()
    body = [",".join(r.split(",")[:-3]) for r in rows[1:]]
    old.write_text("\n".join([",".join(COLUMNS_FIXED_PITCH), *body]) + "\n")
    assert np.array_equal(read_truth_log(old).pitch, np.zeros((3, 3)))


def test_flight_record_csv_round_trips_the_pitch(tmp_path):
    n = 4
    t = np.arange(n) * 0.01
    z = np.zeros((n, 3))
    pitch = np.arange(12.0).reshape(n, 3) * 1e-3
    rec = FlightRecord(t_s=t, pos_W=z, euler=z, pos_d_W=z, euler_d=z, pitch=pitch, pitch_cmd=pitch * 2)
    back = read_csv(write_csv(rec, tmp_path / "r.csv"))
    assert np.array_equal(back.pitch, pitch) and np.array_equal(back.pitch_cmd, pitch * 2)


def test_the_flight_json_records_the_blade_pitches():
    n = 3
    z = np.zeros((n, 3))
    pitch = np.array([[0.0, 0.0, 0.0], [0.01, -0.1, 0.02], [-0.01, 0.1, 0.0]])
    rec = FlightRecord(t_s=np.arange(n) * 0.01, pos_W=z, euler=z, pos_d_W=z, euler_d=z, pitch=pitch)
    out = blade_pitch_summary(rec, {"NI_ALLOC_MODE": 2.0})
    b0 = math.degrees(AF.blade_main.theta0)
    assert out["NI_ALLOC_MODE"] == 2.0 and out["beta0_deg"][0] == pytest.approx(b0)
    assert out["max_deg"][0] == pytest.approx(b0 + math.degrees(0.01))
    assert out["min_deg"][1] == pytest.approx(math.degrees(AF.blade_tail.theta0 - 0.1))
    assert blade_pitch_summary(FlightRecord(t_s=np.arange(n) * 0.01, pos_W=z, euler=z, pos_d_W=z, euler_d=z),
                               {}) is None
