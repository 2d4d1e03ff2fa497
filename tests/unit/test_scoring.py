"""Scores in the paper frames, Table 4, the result JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gcs_scripts.analysis import scoring
from gcs_scripts.analysis.flight_record import FlightRecord


def _flight(n=201, offset=(0.0, 0.0, 0.0), theta_err=0.0, psi_d=0.0, psi=0.0):
    t = np.linspace(-1.0, 9.0, n)
    pos_d = np.column_stack([np.sin(t), np.cos(t), 0.1 * t])
    euler_d = np.column_stack([np.full(n, np.nan), 0.3 * np.sin(t), np.full(n, psi_d)])
    euler = np.column_stack([np.zeros(n), euler_d[:, 1] + theta_err, np.full(n, psi)])
    return FlightRecord(
        t_s=t, pos_W=pos_d + np.asarray(offset), euler=euler, pos_d_W=pos_d, euler_d=euler_d, case="test"
    )


def test_a_perfect_flight_scores_zero():
    s = scoring.score_flight(_flight())
    assert all(v == 0.0 for v in s.rmse.values())
    assert all(v == 0.0 for v in s.max_abs_error.values())


def test_constant_offsets_give_their_magnitude_as_rmse_and_max():
    s = scoring.score_flight(_flight(offset=(0.1, -0.2, 0.03), theta_err=0.01))
    assert s.rmse["x"] == pytest.approx(0.1)
    assert s.rmse["y"] == pytest.approx(0.2)
    assert s.max_abs_error["y"] == pytest.approx(0.2)
    assert s.rmse["z"] == pytest.approx(0.03)
    assert s.rmse["theta"] == pytest.approx(0.01)


def test_rmse_is_never_above_max_abs_error():
    rng = np.random.default_rng(1)
    s = scoring.score_errors(rng.normal(size=(500, 5)))
    for k in scoring.AXES:
        assert s.rmse[k] <= s.max_abs_error[k]


def test_yaw_error_wraps_across_pi():
    s = scoring.score_flight(_flight(psi_d=math.pi - 0.01, psi=-math.pi + 0.01))
    assert s.rmse["psi"] == pytest.approx(0.02, abs=1e-9)


def test_the_default_window_starts_at_path_time_zero():
    f = _flight(offset=(0.5, 0, 0))
    assert scoring.score_flight(f).n_samples == int(np.sum(f.t_s >= 0))
    assert scoring.score_flight(f, t_from_s=None).n_samples == len(f)


def test_paper_table4_constants():
    assert scoring.PAPER_TABLE4_RMSE == {
        "x": 0.0281,
        "y": 0.1913,
        "z": 0.0062,
        "theta": 0.0082,
        "psi": 0.0082,
    }


def test_table_shows_reference_score_and_ratios():
    s = scoring.score_flight(_flight(offset=(0.0281 / 2, 0, 0)))
    text = scoring.format_table(s)
    assert "paper Table 4" in text and "0.1913" in text
    assert "0.500" in text  # x ratio


def test_result_json_has_the_issue_3_schema(tmp_path):
    s = scoring.score_flight(_flight(offset=(0.01, 0.02, 0.0)))
    rec = scoring.result_json(
        case="paper",
        transport="udp",
        feedback="ekf",
        wind="paper",
        seed=1,
        sim_time_s=150.0,
        wall_time_s=10.0,
        score=s,
        saturated_steps=3,
    )
    assert tuple(rec) == scoring.RESULT_KEYS
    assert rec["real_time_factor"] == pytest.approx(15.0)
    assert set(rec["rmse"]) == set(scoring.AXES) == set(rec["max_abs_error"])
    p = scoring.write_json(tmp_path / "r.json", rec)
    assert json.loads(p.read_text())["rmse"]["y"] == pytest.approx(0.02)
    with pytest.raises(ValueError):
        scoring.result_json(
            case="paper",
            transport="carrier-pigeon",
            feedback="ekf",
            wind="none",
            seed=1,
            sim_time_s=1,
            wall_time_s=1,
            score=s,
            saturated_steps=0,
        )


def test_flight_record_rejects_bad_shapes_and_time():
    f = _flight()
    with pytest.raises(ValueError, match="pos_W"):
        FlightRecord(t_s=f.t_s, pos_W=f.pos_W[:, :2], euler=f.euler, pos_d_W=f.pos_d_W, euler_d=f.euler_d)
    with pytest.raises(ValueError, match="increasing"):
        FlightRecord(t_s=f.t_s[::-1], pos_W=f.pos_W, euler=f.euler, pos_d_W=f.pos_d_W, euler_d=f.euler_d)
    with pytest.raises(ValueError):
        f.pos_W[0, 0] = 1.0  # read-only
