"""Off-nominal in-process flights (design.md §5.1, §5.2): paper path, paper wind, EKF feedback.

A late fix is fused at its stamp (the horizon grows to its delay); a plant the controller cannot
fly, or an estimator starved of its fix, ends in a failsafe before the vehicle is lost, never in
an exception or a diverged truth state.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs_scripts.flight.inprocess import fly_in_process

PAPER = {"case": "paper", "wind": "paper", "feedback": "ekf"}


def rmse(r) -> dict[str, float]:
    e = r.pos - r.pos_d
    a = r.euler - r.euler_d
    cols = {"x": e[:, 0], "y": e[:, 1], "z": e[:, 2], "theta": a[:, 1], "psi": a[:, 2]}
    return {k: float(np.sqrt(np.mean(v ** 2))) for k, v in cols.items()}


def test_a_100ms_late_fix_flies_within_2x_the_nominal_rmse_on_every_axis():
    nominal = fly_in_process(seed=1, duration_s=20.0, **PAPER)
    late = fly_in_process(seed=1, duration_s=20.0, sim_overrides=["sensors.fix_latency=0.1"], **PAPER)
    assert nominal.outcome == late.outcome == "ok"
    est = late.outcome_detail["estimator"]
    assert est["horizon_s"] == pytest.approx(0.1) and est["reason"] == "" and est["fix_stale"] <= 5
    a, b = rmse(nominal), rmse(late)
    for axis in a:
        assert b[axis] < 2.0 * a[axis], (axis, a, b)


@pytest.mark.parametrize(("seed", "plant", "sim", "params", "kind"), [
    (2, ["C_T=x2.5"], [], {}, "controller_failure"),
    (1, ["inertia=x3.5"], [], {}, "controller_failure"),
    (1, [], ["sensors.fix_latency=0.04"], {"EKF_HORIZON_MAX": 0.02}, "estimator_failure"),
])
def test_a_flight_the_vehicle_cannot_keep_ends_in_a_failsafe_before_the_truth_diverges(
        seed, plant, sim, params, kind):
    r = fly_in_process(seed=seed, plant=plant, sim_overrides=sim, param_overrides=params, **PAPER)
    assert r.outcome == f"failsafe:{kind}", r.outcome_detail
    fs = r.outcome_detail["failsafes"][0]
    assert fs["action"] in ("land", "disarm", "terminate")
    assert "diverged" not in r.outcome_detail and "error" not in r.outcome_detail
    assert float(np.max(np.abs(r.pos - r.pos_d))) < 5.0        # ended while the vehicle was still near
