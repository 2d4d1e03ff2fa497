"""FlightRecords from what a ground station sees: truth decoding, time alignment, resets."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as M

from autopilot.model import frames
from autopilot.model.geo import Home
from autopilot.navigation.trajectory import make_trajectory
from gcs_scripts.analysis.recording import TelemetryRecorder, flight_from_samples, flight_from_telemetry

HOME = Home(51.0784, -114.1340, 1111.0)


def _wire(msg):
    enc = M.MAVLink(None, srcSystem=1, srcComponent=1)
    return M.MAVLink(None).decode(bytearray(msg.pack(enc)))


def test_forwarded_truth_decodes_into_the_paper_frames():
    rec = TelemetryRecorder()
    rec(
        _wire(
            M.MAVLink_home_position_message(
                int(HOME.lat_deg * 1e7),
                int(HOME.lon_deg * 1e7),
                int(HOME.alt_m * 1000),
                0,
                0,
                0,
                [1, 0, 0, 0],
                0,
                0,
                0,
            )
        )
    )
    pos_W = np.array([3.0, -2.0, 5.0])
    lat, lon, alt = HOME.to_global(*frames.ned_from_w(pos_W))
    q_W = frames.quat_from_euler(0.05, 0.3, -0.7)
    rec(
        _wire(
            M.MAVLink_hil_state_quaternion_message(
                12_340_000,
                [float(c) for c in frames.quat_ned_from_w(q_W)],
                0,
                0,
                0,
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                int(round(alt * 1000)),
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        )
    )
    row = rec.rows("truth")[0]
    assert row[0] == pytest.approx(12.34)
    assert np.allclose(row[1:4], pos_W, atol=0.012)  # degE7 is ~1.1 cm
    assert np.allclose(row[4:7], (0.05, 0.3, -0.7), atol=1e-6)


def test_estimate_rows_pair_local_position_with_the_latest_attitude():
    rec = TelemetryRecorder()
    rec(_wire(M.MAVLink_local_position_ned_message(1000, 1, 2, -3, 0, 0, 0)))  # no attitude yet: dropped
    rec(_wire(M.MAVLink_attitude_message(1000, 0.1, -0.2, 0.3, 0, 0, 0)))
    rec(_wire(M.MAVLink_local_position_ned_message(1010, 1, 2, -3, 0, 0, 0)))
    rows = rec.rows("estimate")
    assert rows.shape == (1, 7)
    assert np.allclose(rows[0], [1.01, 1, -2, 3, 0.1, 0.2, -0.3], atol=1e-6)


def test_samples_align_on_path_time_and_keep_only_the_last_run_after_a_reset():
    traj = make_trajectory("paper", (0.0, 0.0, 5.0))
    t = np.array([5.0, 6.0, 0.0, 0.5, 1.0, 1.0, 1.5, 200.0])  # a reset, a repeat, a sample past the end
    pos = np.zeros((len(t), 3))
    eul = np.zeros((len(t), 3))
    f = flight_from_samples(t, pos, eul, path_start_s=1.0, reference_at=traj.reference, duration_s=150.0)
    assert np.allclose(f.t_s, [-1.0, -0.5, 0.0, 0.5])
    assert np.allclose(f.pos_d_W[0], traj.reference(0.0).pos_W)  # before the path: its start pose
    assert np.allclose(f.pos_d_W[3], traj.reference(0.5).pos_W)
    assert np.isnan(f.euler_d[:, 0]).all()


def test_without_a_trajectory_the_desired_state_is_the_autopilots_target():
    rec = TelemetryRecorder()
    rec(_wire(M.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0)))
    for k in range(5):
        rec(
            _wire(
                M.MAVLink_position_target_local_ned_message(
                    k * 100, 1, 0, 1.0 * k, 0, -5, 0, 0, 0, 0, 0, 0, 0.2, 0
                )
            )
        )
        rec(_wire(M.MAVLink_local_position_ned_message(k * 100 + 50, 1.0 * k, 0, -5, 0, 0, 0)))
        rec(
            _wire(
                M.MAVLink_actuator_output_status_message(
                    k * 100_000, 5, [0.5 + 0.1 * k, 0.2, 0.5, 0, 0] + [0] * 27
                )
            )
        )
    f = flight_from_telemetry(rec, "estimate")
    assert np.allclose(f.pos_d_W[:, 0], [0, 1, 2, 3, 4]) and np.allclose(f.pos_d_W[:, 2], 5.0)
    assert np.allclose(f.euler_d[:, 2], -0.2)
    assert np.allclose(f.commands[:, 0], [0.5, 0.6, 0.7, 0.8, 0.9])  # held onto the state times
