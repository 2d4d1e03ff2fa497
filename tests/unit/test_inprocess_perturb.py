"""In-process flights with a perturbed plant (design.md §3.7) and their outcome (design.md §7.1).

Short truth-feedback hovers (no EKF alignment): each flight is a fraction of a second of wall time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gcs_scripts.flight.inprocess as inprocess
from autopilot.core import FlightCore
from autopilot.model.airframe import ConfigError
from gcs_scripts.analysis.outcome import (
    DIVERGED_POS_ERROR_M,
    diverged_at,
    failsafe_kind,
    flight_outcome,
    sample_diverged,
)
from gcs_scripts.flight.inprocess import fly_in_process
from sitl.trim import TrimError

HOVER = {"case": "hover", "wind": "none", "feedback": "truth", "seed": 1}


class _Spy(FlightCore):
    """A FlightCore that records the model and parameters it was built with."""

    built: list = []

    def __init__(self, airframe, params, *args, **kw):
        super().__init__(airframe, params, *args, **kw)
        _Spy.built.append((airframe, {name: params[name] for name in params.names()}))


def test_the_autopilot_model_and_parameters_are_unchanged_by_plant_changes(monkeypatch):
    monkeypatch.setattr(inprocess, "FlightCore", _Spy)
    _Spy.built = []
    nominal = fly_in_process(**HOVER, duration_s=0.3)
    perturbed = fly_in_process(**HOVER, duration_s=0.3, plant=["mass=x1.2", "C_T=x0.9", "inertia=x1.5"],
                               sim_overrides=["sensors.fix_latency=0.04"])
    (af0, p0), (af1, p1) = _Spy.built
    assert af0 == af1 and af0.mass == 5.0
    assert p0 == p1
    assert nominal.plant == {}
    assert perturbed.plant["mass"] == {"factor": 1.2, "result": {"mass": pytest.approx(6.0)}}
    assert perturbed.plant["sim"] == {"sensors.fix_latency": 0.04}
    # ...while the plant is changed: it hovers at its own (heavier) trim
    assert not np.allclose(perturbed.actuators[0], nominal.actuators[0])


def test_a_perturbed_plant_starts_in_its_own_hover_trim():
    res = fly_in_process(**HOVER, duration_s=0.3, plant=["mass=x1.2"])
    assert res.outcome == "ok"
    assert np.max(np.abs(res.pos - res.pos_d)) < 2e-3   # no drop at the start: an equilibrium


def test_no_hover_trim_is_a_one_line_trim_error():
    with pytest.raises(TrimError) as err:
        fly_in_process(**HOVER, duration_s=0.3, plant=["mass=x3"])
    assert "no hover trim" in str(err.value) and "mass=x3" in str(err.value) and "\n" not in str(err.value)


def test_a_bad_spec_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown name"):
        fly_in_process(**HOVER, duration_s=0.3, plant=["wingspan=x2"])
    with pytest.raises(ConfigError, match="unknown key"):
        fly_in_process(**HOVER, duration_s=0.3, sim_overrides=["sensors.nope=1"])


#: The failure detector off (design.md §5.2), so a plant the controller cannot fly runs on to divergence.
NO_DETECTOR = {"FD_FAIL_R": 0.0, "FD_FAIL_P": 0.0, "FD_FAIL_POS": 0.0}


def test_a_plant_the_controller_cannot_fly_trips_the_controller_failsafe_before_it_tips_over():
    res = fly_in_process(**HOVER, duration_s=5.0, plant=["b=-0.26"])  # rotors swapped: roll reversed
    assert res.outcome == "failsafe:controller_failure"
    assert "diverged" not in res.outcome_detail


def test_a_plant_the_controller_cannot_fly_ends_diverged():
    res = fly_in_process(**HOVER, duration_s=5.0, plant=["b=-0.26"], param_overrides=NO_DETECTOR)
    assert res.outcome == "diverged"
    assert res.outcome_detail["diverged"]["reason"] == "tilt above 90 deg"
    assert res.t[-1] < 5.0 and len(res.t) == len(res.pos) == len(res.actuators)  # stopped there


def test_an_exception_in_the_flight_is_its_outcome(monkeypatch):
    calls = {"n": 0}
    real = inprocess.Plant.step

    def step(self, cmd):
        calls["n"] += 1
        if calls["n"] > 20:
            raise ZeroDivisionError("float division by zero")
        return real(self, cmd)

    monkeypatch.setattr(inprocess.Plant, "step", step)
    res = fly_in_process(**HOVER, duration_s=1.0)
    assert res.outcome == "exception:ZeroDivisionError"
    assert res.outcome_detail["error"] == "ZeroDivisionError: float division by zero"
    assert 0 < len(res.t) <= 21 and len(res.t) == len(res.pos)


def test_an_estimator_failure_is_a_failsafe_outcome(monkeypatch):
    state = {"n": 0}

    def ok(self):
        state["n"] += 1
        return state["n"] < 30

    monkeypatch.setattr(inprocess.FlightCore, "estimator_ok", property(ok))
    res = fly_in_process(**HOVER, duration_s=3.0)
    assert res.outcome == "failsafe:estimator_failure"
    fs = res.outcome_detail["failsafes"][0]
    assert fs["kind"] == "estimator_failure" and fs["t_s"] < 1.0
    assert res.t[-1] == pytest.approx(fs["t_s"])


# --- the definitions -------------------------------------------------------------------------
def test_outcome_precedence():
    assert flight_outcome([], False) == "ok"
    assert flight_outcome([], True) == "diverged"
    assert flight_outcome(["geofence", "estimator_failure"], True) == "failsafe:geofence"
    assert flight_outcome(["geofence"], True, KeyError("x")) == "exception:KeyError"


def test_failsafe_statustexts_map_back_to_condition_names():
    assert failsafe_kind("Failsafe: Estimator failure - land") == "estimator_failure"
    assert failsafe_kind("Failsafe: Simulator link lost - disarm") == "sim_link_loss"
    assert failsafe_kind("Failsafe: Geofence breached - rtl") == "geofence"
    assert failsafe_kind("Mode LAND") is None
    assert failsafe_kind("Failsafe: something else - land") is None


def test_the_per_sample_and_the_array_divergence_tests_agree():
    rng = np.random.default_rng(3)
    n = 400
    pos_d = np.tile([0.0, 0.0, 5.0], (n, 1))
    pos = pos_d + rng.normal(scale=2.5, size=(n, 3))
    euler = rng.uniform(-2.0, 2.0, size=(n, 3))
    pos[7, 1] = math.nan
    from autopilot.model.frames import quat_from_euler
    per_sample = [sample_diverged(pos[i], quat_from_euler(*euler[i]), pos_d[i]) for i in range(n)]
    first = diverged_at(pos, euler, pos_d)
    i = next(i for i, why in enumerate(per_sample) if why is not None)
    assert first == (i, per_sample[i])
    assert sample_diverged([0, 0, 5.0], [1, 0, 0, 0], [0, 0, 5.0]) is None
    assert sample_diverged([0, 0, 5.0 + DIVERGED_POS_ERROR_M + 0.01], [1, 0, 0, 0], [0, 0, 5.0]) is not None
    assert sample_diverged([0, 0, 0.01], [1, 0, 0, 0], [0, 0, 0.0]) == "ground contact during the path"
    assert diverged_at(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3))) is None


# --- the UDP command's JSON for a flight that did not complete ----------------------------------
def _args(tmp_path):
    import argparse
    return argparse.Namespace(case="hover", feedback="ekf", wind="paper", seed=2, json=tmp_path / "r.json",
                              plant=["mass=x1.2"], sim=[])


@pytest.mark.parametrize("texts, exc, outcome", [
    (["Mode OFFBOARD", "Failsafe: Estimator failure - land", "Mode LAND"], "aborted",
     "failsafe:estimator_failure"),
    (["Disarmed"], "aborted", "diverged"),
    ([], "timeout", "exception:WaitTimeout"),
])
def test_a_udp_flight_that_did_not_complete_still_writes_its_json(tmp_path, capsys, texts, exc, outcome):
    import json

    from autopilot.model.airframe import Airframe
    from autopilot.model.sim_config import load_sim_config
    from gcs_scripts.client.waits import WaitTimeout
    from gcs_scripts.flight.plan import FlightAborted
    from gcs_scripts.flight.session import _report_failed_udp
    from sitl.perturb import plant_setup

    err = (FlightAborted("the vehicle left OFFBOARD for LAND") if exc == "aborted"
           else WaitTimeout("clock", 5.0, None, stalled=True))
    err.statustexts = texts
    setup = plant_setup(Airframe.from_yaml(), load_sim_config(), ["mass=x1.2"])
    assert _report_failed_udp(_args(tmp_path), err, setup, 3.0) == 0
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["outcome"] == outcome and res["transport"] == "udp" and res["seed"] == 2
    assert all(math.isnan(v) for v in res["rmse"].values())
    assert res["plant"]["mass"]["factor"] == 1.2
    assert "Traceback" not in capsys.readouterr().err
