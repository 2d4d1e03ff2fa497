"""The IMU bias-step test (autopilot.estimation.imu_bias, design.md §5.3.1): a step in the gyro's
or the accelerometer's bias is named within a bound and re-learnt; a bad fix alone, a noisy
sensor or a shock is never blamed on the IMU."""

import numpy as np
import pytest
from test_ekf import cfg, fly, make_truth, paper_truth

from autopilot.estimation.imu_bias import ImuBiasCheck
from autopilot.fault_log import FaultLog, fault_from_text

STEP_S = 10.0
GYRO_STEP = np.array([0.05, -0.05, 0.05])     # sitl/faults.py's WRONG_SENSOR steps
ACCEL_STEP = np.array([0.5, -0.5, 0.5])


def _bias_run(part: str, seed: int = 1):
    step = (STEP_S, GYRO_STEP if part == "gyro" else ACCEL_STEP)
    tr = make_truth(16.0, seed=seed, **{f"{part}_bias_step": step})
    return tr, fly(tr, cfg(), t_end_s=16.0)


@pytest.mark.parametrize("part, within_s", [("gyro", 1.0), ("accel", 0.7)])
def test_a_bias_step_is_named_within_a_bound_and_re_learnt_without_divergence(part, within_s):
    tr, r = _bias_run(part)
    (fault,) = r.ekf.imu_faults()
    assert fault[:2] == (part, "wrong")
    assert STEP_S < fault[2] * 1e-6 <= STEP_S + within_s
    assert not any(h.diverged for _, h in r.health)
    assert r.ekf.sensor_faults() == []        # neither the magnetometer nor the barometer blamed
    assert r.ekf.health().fix.consecutive_rejected == 0
    nav = r.ekf.nav()
    est, true = (nav.gyro_bias, tr.bg[-1]) if part == "gyro" else (nav.accel_bias, tr.ba[-1])
    tol = 0.01 if part == "gyro" else 0.05    # re-learnt: within the turn-on ranges of design.md §3.6
    assert np.max(np.abs(est - true)) < tol, (est, true)


def test_without_the_test_the_same_gyro_step_is_not_named():
    tr = make_truth(16.0, seed=1, gyro_bias_step=(STEP_S, GYRO_STEP))
    r = fly(tr, cfg(imu_bias=0), t_end_s=16.0)
    assert r.ekf.imu_faults() == []


@pytest.mark.parametrize("jump_sd", [10.0, 0.0])
def test_a_fix_that_jumps_is_not_blamed_on_the_imu(jump_sd):
    """Re-anchored (EKF_EVP_JMP, design.md §5.3) or, with that off, reset to (§5.2): the fix's
    own recovery, never the IMU's."""
    tr = paper_truth(30.0, seed=2)
    r = fly(tr, cfg(fix_jump_sd=jump_sd), t_end_s=30.0, fix_jump=(10.0, np.array([1.0, 0.0, 0.0])))
    assert r.ekf.imu_faults() == []
    assert len(r.ekf.fix_reanchors()) == 1 if jump_sd else r.ekf.health().resets >= 1


@pytest.mark.parametrize("what", ["fix", "mag", "accel", "gyro"])
def test_ten_times_a_sensors_noise_is_not_blamed_on_the_imu(what):
    tr = make_truth(40.0, seed=4)
    rng = np.random.default_rng(9)
    n = len(tr.t_us)
    if what == "fix":
        tr.fix = tr.p + rng.normal(0, 0.1, (n, 3))
    elif what == "mag":
        tr.mag = tr.mag + rng.normal(0, 0.03, (n, 3))
    elif what == "accel":
        tr.accel = tr.accel + rng.normal(0, 0.3, (n, 3))
    else:
        tr.gyro = tr.gyro + rng.normal(0, 0.03, (n, 3))
    r = fly(tr, cfg(), t_end_s=40.0)
    assert r.ekf.imu_faults() == []


def test_the_nominal_filter_never_fires_over_seeds():
    for seed in (1, 2, 3):
        r = fly(make_truth(60.0, seed=seed), cfg(), t_end_s=60.0)
        assert r.ekf.imu_faults() == [], seed


# --- the test on its own ----------------------------------------------------------------------

def _feed(chk, t_us, fix, mag, accepted=(True, True)):
    chk.observe("fix", t_us, fix, (1.0, 1.0, 1.0), accepted[0])
    chk.observe("mag", t_us, mag, (1.0, 1.0, 1.0), accepted[1])
    return chk.update(t_us)


def _ramp(chk, rate_per_s, fix_axes, mag_axes, t0_us=0, n=100, seed=0):
    """After 3 s of innovations at their model, normalised innovations growing at
    ``rate_per_s`` σ/s on the given axes, 50 Hz, from ``t0_us``."""
    rng = np.random.default_rng(seed)
    if chk._ev["fix"].t0_us is None:
        for k in range(150):
            _feed(chk, t0_us - 3_000_000 + k * 20_000, rng.normal(0, 1, 3), rng.normal(0, 1, 3))
    fired = []
    for k in range(n):
        t = t0_us + k * 20_000
        g = rate_per_s * k * 0.02
        fix = [g if i in fix_axes else 0.0 for i in range(3)] + rng.normal(0, 1, 3)
        mag = [g if i in mag_axes else 0.0 for i in range(3)] + rng.normal(0, 1, 3)
        part = _feed(chk, t, fix, mag)
        if part:
            fired.append((part, t))
    return fired


def test_both_witnesses_rising_together_name_the_gyro_and_the_fix_alone_the_accel():
    t0 = 3_000_000
    assert _ramp(ImuBiasCheck(), 10.0, (0,), (1,), t0)[0][0] == "gyro"
    assert _ramp(ImuBiasCheck(), 10.0, (2,), (), t0)[0][0] == "accel"
    assert _ramp(ImuBiasCheck(), 10.0, (0, 1), (), t0)[0][0] == "accel"
    assert _ramp(ImuBiasCheck(), 10.0, (), (0, 1, 2), t0) == []  # the magnetometer alone: its own


def test_the_accelerometer_needs_the_stronger_witness():
    chk = ImuBiasCheck()
    (fired,) = _ramp(chk, 10.0, (0,), (), 3_000_000)
    two = ImuBiasCheck()
    (both,) = _ramp(two, 10.0, (0,), (1,), 3_000_000)
    assert both[1] < fired[1]                 # two witnesses at the ratio, one at twice it


def test_a_barometer_that_contradicts_the_fix_vertically_vetoes_the_accel():
    chk = ImuBiasCheck()
    rng = np.random.default_rng(1)
    fired = []
    for k in range(250):
        t = k * 20_000
        g = 10.0 * max(0.0, k - 150) * 0.02
        chk.observe("baro", t, (-g + rng.normal(),), (1.0,), True)
        part = _feed(chk, t, (0.0, 0.0, g) + rng.normal(0, 1, 3), rng.normal(0, 1, 3))
        if part:
            fired.append(part)
    assert fired == []


def test_a_sensor_that_jumps_gives_no_evidence():
    chk = ImuBiasCheck()
    for k in range(100):                         # rejected from its first sample: a jump
        assert _feed(chk, k * 20_000, (0.0, 0.0, 80.0), (0.0, 30.0, 0.0), (False, False)) is None
    assert chk.fired == {}


def test_white_noise_ten_times_the_model_is_not_coherent():
    chk = ImuBiasCheck()
    rng = np.random.default_rng(5)
    for k in range(50_000):
        _feed(chk, k * 20_000, rng.normal(0, 10.0, 3), rng.normal(0, 10.0, 3))
    assert chk.fired == {}


def test_once_fired_a_part_is_held_then_never_fired_again():
    chk = ImuBiasCheck(hold_s=3.0)
    (first,) = _ramp(chk, 10.0, (2,), (), t0_us=3_000_000)
    assert chk.holding(first[1] + 1) and not chk.holding(first[1] + 3_000_001)
    assert _ramp(chk, 10.0, (2,), (), t0_us=first[1] + 4_000_000) == []


def test_a_shock_drops_the_evidence_and_pauses_the_test():
    chk = ImuBiasCheck()
    assert _ramp(chk, 10.0, (2,), (), t0_us=3_000_000, n=10) == []   # half-way to the bound
    chk.shock_seen(3_200_000)
    assert _ramp(chk, 10.0, (2,), (), t0_us=3_220_000, n=40) == []   # within fresh_s of the shock
    assert _ramp(chk, 10.0, (2,), (), t0_us=4_300_000)[0][0] == "accel"


def test_bad_settings_are_refused():
    for bad in ({"tau_s": 0.0}, {"ratio": -1.0}, {"base_s": 0.0}, {"persist_s": -0.1},
                {"fresh_s": 0.0}):
        with pytest.raises(ValueError):
            ImuBiasCheck(**bad)


def test_the_report_is_in_px4_words_and_reads_back_with_its_action():
    log = FaultLog()
    (f,) = log.update(1_000_000, [("gyro", "wrong", 900_000)], False, None)
    assert f.text == "Gyro #0 fail: HIGH BIAS!" and f.type == "wrong" and "re-learnt" in f.action
    assert fault_from_text(f.text) == ("gyro", 1, "wrong", f.action)
    assert log.update(1_100_000, [("gyro", "wrong", 900_000)], False, None) == []   # once
