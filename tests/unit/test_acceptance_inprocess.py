"""The flight-control acceptance, flown in-process: the real plant and the flight core, no sockets.

Each test is a flight card: fly a case with ``gcs_scripts.flight.inprocess.fly_in_process`` and
assert what the issue demands. Start: hovering at the full-plant trim at the path's start
point, 5 m above the ground; EKF feedback aligns there first (design.md §4.7, §7).
Figures measured when these were written are in the comments (seed 1).
"""

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import chi2

from gcs_scripts.analysis.flight_record import from_inprocess
from gcs_scripts.analysis.scoring import AXES, PAPER_TABLE4_RMSE, score_flight
from gcs_scripts.flight.inprocess import fly_in_process

pytestmark = pytest.mark.slow


def _score(res, t_from_s=0.0):
    return score_flight(from_inprocess(res), t_from_s=t_from_s)


def _assert_beats_table4(score):
    worse = {k: (score.rmse[k], PAPER_TABLE4_RMSE[k]) for k in AXES if score.rmse[k] > PAPER_TABLE4_RMSE[k]}
    assert not worse, f"RMSE above paper Table 4 (ours, paper): {worse}"


@pytest.mark.parametrize("wind", ["paper", "none"], ids=["test2-wind", "test1-calm"])
def test_paper_path_with_the_ekf_in_the_loop_beats_table4_and_the_ekf_is_consistent(wind):
    # measured, Test 2: x 0.0214, y 0.0046, z 0.0032, theta 0.0008, psi 0.0019;
    # NEES 13.6, position error 4.0 mm RMS, attitude error 0.13 deg RMS
    res = fly_in_process("paper", wind=wind, feedback="ekf", seed=1, nees_every=10)
    _assert_beats_table4(_score(res))
    lo, hi = chi2.ppf(0.025, 15), chi2.ppf(0.975, 15)
    assert lo < res.nees.mean() < hi, res.nees.mean()
    pos_rms = np.sqrt(np.mean(np.sum(res.est_err[:, 0:3] ** 2, axis=1)))
    att_rms = np.degrees(np.sqrt(np.mean(np.sum(res.est_err[:, 6:9] ** 2, axis=1))))
    assert pos_rms < 0.01, pos_rms
    assert att_rms < 0.5, att_rms


@pytest.mark.parametrize("wind", ["paper", "none"], ids=["test2-wind", "test1-calm"])
def test_paper_path_with_truth_feedback_beats_table4_near_the_prototype(wind):
    # design.md §4.7 prototype (truth, NDI): x 0.021, y 0.024, z 0.0014, theta 0.0004, psi 0.0001
    s = _score(fly_in_process("paper", wind=wind, feedback="truth", seed=1))
    _assert_beats_table4(s)
    assert s.rmse["x"] < 0.025 and s.rmse["z"] < 0.003 and s.rmse["theta"] < 0.001


def _paper_profile() -> dict[str, float]:
    """params/paper-table2.yaml: the paper's control law with its Table 2 gains."""
    path = Path(__file__).resolve().parents[2] / "params" / "paper-table2.yaml"
    values = yaml.safe_load(path.read_text())
    assert values["NI_LAT_LAW"] == 0 and values["NI_NN_EN"] == 1
    return {k: float(v) for k, v in values.items()}


def test_the_paper_profile_sets_every_table2_gain_and_otherwise_the_defaults_are_the_rest_of_table2():
    from autopilot.params.store import ParamStore

    paper = ParamStore.load(values_path=None)
    for name, value in _paper_profile().items():
        paper.set(name, value)
    table2 = {"NI_POS_X_P": 3.1, "NI_POS_X_I": 0.1, "NI_POS_X_D": 2.7, "NI_LAT_Y_P": 0.9, "NI_LAT_Y_D": 1.4,
              "NI_POS_Z_P": 5.3, "NI_POS_Z_I": 1.0, "NI_POS_Z_D": 2.9, "NI_ATT_R_P": 2.9, "NI_ATT_R_D": 16.0,
              "NI_ATT_P_P": 2.0, "NI_ATT_P_D": 13.3, "NI_ATT_Y_P": 4.8, "NI_ATT_Y_D": 16.0}
    assert {k: paper[k] for k in table2} == pytest.approx(table2)


@pytest.mark.parametrize("feedback", ["ekf", "truth"])
@pytest.mark.parametrize("wind", ["paper", "none"], ids=["test2-wind", "test1-calm"])
def test_the_paper_profile_beats_table4(wind, feedback):
    # params/paper-table2.yaml, the paper's NDI + sigma-pi law with Table 2 gains. Measured (x, y,
    # z, theta, psi): Test 2 EKF 0.0213 0.0214 0.0032 0.0008 0.0019, truth 0.0203 0.0190 0.0015
    # 0.0003 0.0001 (the prototype of design.md §4.7: 0.0207 0.0239 0.0014 0.0004 0.0001); Test 1
    # EKF 0.0215 0.0098 0.0032 0.0008 0.0019, truth 0.0205 0.0060 0.0014 0.0004 0.0001
    _assert_beats_table4(_score(fly_in_process("paper", wind=wind, feedback=feedback, seed=1,
                                               param_overrides=_paper_profile())))


def test_the_sigma_pi_network_cuts_paper_ndi_lateral_error_by_30_percent_in_wind():
    # the paper's configuration (params/paper-table2.yaml), network on and off; measured y
    # 0.0214 with the network, 0.0700 without (EKF feedback)
    on = _score(fly_in_process("paper", wind="paper", feedback="ekf", seed=1,
                               param_overrides=_paper_profile()))
    off = _score(fly_in_process("paper", wind="paper", feedback="ekf", seed=1,
                                param_overrides={**_paper_profile(), "NI_NN_EN": 0}))
    assert on.rmse["y"] <= 0.7 * off.rmse["y"], (on.rmse["y"], off.rmse["y"])
    _assert_beats_table4(on)


def test_hover_in_paper_wind_holds_position_within_3cm_rms_on_every_axis():
    # default INDI lateral law: x 0.0056, y 0.0051, z 0.0036 (paper NDI + network: y 0.0361 before
    # the roll P and heading-frame defaults of docs/decisions.md "Lateral stiffness with the EKF")
    s = _score(fly_in_process("hover", wind="paper", feedback="ekf", seed=1, duration_s=60.0))
    assert max(s.rmse["x"], s.rmse["y"], s.rmse["z"]) <= 0.03, s.rmse


@pytest.mark.parametrize("theta", [0.8, 1.45])
def test_pitch_hover_with_truth_feedback_holds_position_within_2cm_once_the_ramp_is_over(theta):
    # the ramp is 2 s + 5 s (autopilot.navigation.trajectory defaults); 1.45 rad is the largest pitch
    # that holds with the default limits (1.46 saturates the tilt); measured peak 3.6 mm at 0.8
    res = fly_in_process("pitch-hover", wind="none", feedback="truth", seed=1, theta_target_rad=theta)
    rec = from_inprocess(res).window(8.0, None)
    err = np.linalg.norm(rec.pos_W - rec.pos_d_W, axis=1)
    assert err.max() < 0.02, err.max()
    assert abs(rec.euler[-1, 1] - theta) < 0.01


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_pitch_hover_with_the_ekf_holds_position_within_2cm_once_the_ramp_is_over(seed):
    # the bound with the EKF in the loop, on four sensor-noise seeds. Measured peaks of
    # the 3-D error after t = 8 s: 1.69, 1.76, 1.23, 1.77 cm (RMS 0.79-0.92 cm); 3.0, 1.4, 2.2,
    # 2.3 cm before the roll loop and the INDI lateral gains were stiffened and the x/y loops
    # moved to the heading frame (docs/decisions.md "Lateral stiffness with the EKF").
    res = fly_in_process("pitch-hover", wind="none", feedback="ekf", seed=seed, theta_target_rad=0.8)
    rec = from_inprocess(res).window(8.0, None)
    err = np.linalg.norm(rec.pos_W - rec.pos_d_W, axis=1)
    assert err.max() < 0.02, err.max()
    assert abs(rec.euler[-1, 1] - 0.8) < 0.01
