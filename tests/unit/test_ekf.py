"""Requirements of the Navig8 EKF (design.md §5).

The truth is analytic: the paper path (Eq. 43) with smooth attitude, so the body rates and the
specific force are exact; the sensors are simulated here with the design.md §3.6 noise figures
(seeded): gyro 0.003 rad/s, accel 0.03 m/s² per sample at 100 Hz, turn-on biases and random
walks, magnetometer 0.003 gauss at 100 Hz, fix 0.01 m at 50 Hz with latency, baro 0.1 m at 50 Hz.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import pytest
from scipy.stats import chi2

from autopilot.estimation.ekf import PARAM_NAMES, EkfConfig, EkfHealth, Navig8EKF
from autopilot.model.datatypes import BaroSample, ImuSample, MagSample, PositionFix
from autopilot.model.frames import (
    R_from_euler,
    euler_from_quat,
    euler_rate_matrix_inv,
    quat_from_euler,
    quat_to_R,
    w_from_ned,
)
from autopilot.params.store import ParamStore, load_schema

G = 9.81
MAG_W = w_from_ned([0.21, 0.0, 0.43])
DT_US = 10_000
NEES_BAND = (chi2.ppf(0.025, 15), chi2.ppf(0.975, 15))     # (6.26, 27.49)


def cfg(**changes) -> EkfConfig:
    return EkfConfig.defaults(MAG_W, G).replace(**changes)


@dataclasses.dataclass
class Truth:
    t_us: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    bg: np.ndarray
    ba: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    fix: np.ndarray
    baro: np.ndarray


def make_truth(T: float, seed: int, stationary: bool = False, accel_bias_step=None,
               gyro_bias_step=None) -> Truth:
    """Paper path (x = 10 sin 0.1t, y = 2 cos 0.1t + 2, z = sin 0.1t, ψ = sin 0.05t, θ = 0.3 sin 0.1t,
    φ = 0.05 sin 0.2t) at 2 m height, or at rest, with the sensors of design.md §3.6."""
    rng = np.random.default_rng(seed)
    n = int(round(T * 1e6 / DT_US)) + 1
    t_us = np.arange(n, dtype=np.int64) * DT_US
    t = t_us * 1e-6
    k = 0.0 if stationary else 1.0
    s1, c1 = np.sin(0.1 * t), np.cos(0.1 * t)
    p = np.stack([10 * s1 * k, (2 * c1 + 2) * k, s1 * k + 2.0], -1)
    v = k * np.stack([c1, -0.2 * s1, 0.1 * c1], -1)
    a = k * np.stack([-0.1 * s1, -0.02 * c1, -0.01 * s1], -1)
    rest = np.array([0.02, -0.03, 0.7])
    eul = np.stack([0.05 * np.sin(0.2 * t), 0.3 * s1, np.sin(0.05 * t)], -1) * k + (1 - k) * rest
    deul = k * np.stack([0.01 * np.cos(0.2 * t), 0.03 * c1, 0.05 * np.cos(0.05 * t)], -1)
    R = np.array([R_from_euler(*e) for e in eul])
    q = np.array([quat_from_euler(*e) for e in eul])
    omega = np.array([euler_rate_matrix_inv(e[0], e[1]) @ d for e, d in zip(eul, deul)])
    f_B = np.einsum("nji,nj->ni", R, a + np.array([0.0, 0.0, G]))      # Rᵀ (a - g_W)
    m_B = np.einsum("nji,j->ni", R, MAG_W)
    dt = DT_US * 1e-6
    bg = rng.uniform(-0.01, 0.01, 3) + np.cumsum(rng.normal(0, 1e-4 * np.sqrt(dt), (n, 3)), 0)
    ba = rng.uniform(-0.05, 0.05, 3) + np.cumsum(rng.normal(0, 1e-3 * np.sqrt(dt), (n, 3)), 0)
    if accel_bias_step is not None:
        ba[t >= accel_bias_step[0]] += accel_bias_step[1]
    if gyro_bias_step is not None:
        bg[t >= gyro_bias_step[0]] += gyro_bias_step[1]
    return Truth(t_us=t_us, p=p, v=v, a=a, q=q, omega=omega, bg=bg, ba=ba,
                 gyro=omega + bg + rng.normal(0, 0.003, (n, 3)),
                 accel=f_B + ba + rng.normal(0, 0.03, (n, 3)),
                 mag=m_B + rng.normal(0, 0.003, (n, 3)),
                 fix=p + rng.normal(0, 0.01, (n, 3)),
                 baro=p[:, 2] + 0.3 + rng.normal(0, 0.1, n))


@dataclasses.dataclass
class Run:
    ekf: Navig8EKF
    nees: np.ndarray
    pos_err: np.ndarray
    att_err: np.ndarray
    health: list          # (time_s, EkfHealth) once per 10 steps


def fly(tr: Truth, c: EkfConfig, latency_us: int = 10_000, outlier_step: int | None = None,
        fix_stop_s: float = np.inf, start_s: float = 1.0, t_end_s: float | None = None,
        fix_jump: tuple[float, np.ndarray] | None = None, fix_err=None, baro_err=None,
        fix_reset_counter=None) -> Run:
    """Initialise at the truth at ``start_s`` and run: per 100 Hz step predict, mag, the fix measured
    ``latency_us`` ago (every 2nd step), baro (every 2nd step). ``fix_err(t_s)`` (3,) and
    ``baro_err(t_s)`` are added to the fix and the barometer; ``fix_reset_counter(t_s)`` is the
    fix's reset_counter."""
    ekf = Navig8EKF(c)
    k0 = int(round(start_s * 1e6 / DT_US))
    ekf.initialise(int(tr.t_us[k0]), tr.p[k0], tr.v[k0], tr.q[k0])
    lat = latency_us // DT_US
    n = len(tr.t_us) if t_end_s is None else int(round(t_end_s * 1e6 / DT_US)) + 1
    nees, pe, ae, hist = [], [], [], []
    for k in range(k0 + 1, n):
        t = int(tr.t_us[k])
        ekf.predict(ImuSample(t, tr.gyro[k], tr.accel[k]))
        ekf.update_mag(MagSample(t, tr.mag[k]))
        km = k - lat
        if km > k0 and km % 2 == 0 and tr.t_us[km] * 1e-6 < fix_stop_s:
            z = tr.fix[km] + (np.array([1.0, 0.0, 0.0]) if km == outlier_step else 0.0)
            if fix_jump is not None and tr.t_us[km] * 1e-6 >= fix_jump[0]:
                z = z + fix_jump[1]
            if fix_err is not None:
                z = z + fix_err(tr.t_us[km] * 1e-6)
            rc = 0 if fix_reset_counter is None else fix_reset_counter(tr.t_us[km] * 1e-6)
            ekf.update_position(PositionFix(int(tr.t_us[km]), z, np.full(3, 1e-4), rc))
        if k % 2 == 0:
            b = float(tr.baro[k]) + (0.0 if baro_err is None else baro_err(t * 1e-6))
            ekf.update_baro(BaroSample(t, b, 1000.0))
        if k % 10 == 0:
            hist.append((t * 1e-6, ekf.health()))
        if k - k0 > 100:
            dx = ekf.error_state(tr.p[k], tr.v[k], tr.q[k], tr.bg[k], tr.ba[k])
            nees.append(ekf.nees(tr.p[k], tr.v[k], tr.q[k], tr.bg[k], tr.ba[k]))
            pe.append(dx[0:3])
            ae.append(dx[6:9])
    return Run(ekf, np.array(nees), np.array(pe), np.array(ae), hist)


def rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


@cache
def paper_truth(T: float = 100.0, seed: int = 1) -> Truth:
    return make_truth(T, seed)


@cache
def nominal_run() -> Run:
    return fly(paper_truth(), cfg())


# --- acceptance point 3 ----------------------------------------------------------------------

def test_average_nees_is_inside_the_95_percent_band_for_15_dof():
    r = nominal_run()
    assert NEES_BAND[0] < r.nees.mean() < NEES_BAND[1], r.nees.mean()
    assert 10.0 < r.nees.mean() < 20.0        # and near 15 (measured 15.1)


def test_attitude_error_is_below_half_a_degree_rms():
    assert np.degrees(rms(nominal_run().att_err)) < 0.5


def test_position_error_is_below_one_centimetre_rms():
    assert rms(nominal_run().pos_err) < 0.01


def test_fix_and_mag_nis_average_near_three():
    h = nominal_run().ekf.health()
    assert 2.7 < h.fix.nis_mean < 3.3
    assert 2.7 < h.mag.nis_mean < 3.3
    assert h.fix.accepted > 4900 and h.mag.accepted > 9800
    assert not h.diverged and not h.starved


# --- delayed fusion ----------------------------------------------------------------------------

def test_a_20ms_late_fix_fused_at_its_stamp_keeps_consistency_and_naive_fusion_loses_it():
    tr = paper_truth()
    delayed = fly(tr, cfg(), latency_us=20_000, t_end_s=40.0)
    naive = fly(tr, cfg(delayed_fusion=False), latency_us=20_000, t_end_s=40.0)
    assert NEES_BAND[0] < delayed.nees.mean() < NEES_BAND[1]
    assert naive.nees.mean() > 3 * delayed.nees.mean()        # measured 119 against 15.3
    assert rms(naive.pos_err) > 2 * rms(delayed.pos_err)


def test_delayed_fusion_with_latency_matches_the_zero_latency_filter():
    tr = paper_truth()
    zero = fly(tr, cfg(), latency_us=0, t_end_s=10.0)
    late = fly(tr, cfg(), latency_us=10_000, t_end_s=10.0)
    # same measurements fused at the same epochs: identical up to the output time
    np.testing.assert_allclose(late.pos_err, zero.pos_err, atol=1e-12)


def test_a_fix_older_than_a_fixed_horizon_is_dropped_as_stale():
    tr = paper_truth()
    r = fly(tr, cfg(horizon_s=0.01, horizon_max_s=0.0), latency_us=30_000, t_end_s=3.0)
    h = r.ekf.health()
    assert h.fix.stale > 90 and h.fix.accepted == 0
    assert h.horizon_s == 0.01 and r.ekf.status().fix_stale == h.fix.stale


def test_the_nominal_10ms_fix_keeps_the_20ms_horizon():
    assert nominal_run().ekf.health().horizon_s == 0.02


@pytest.mark.parametrize("latency_ms", [40, 100])
def test_a_late_fix_grows_the_horizon_to_its_delay_and_is_fused_at_its_stamp(latency_ms):
    tr = paper_truth()
    r = fly(tr, cfg(), latency_us=latency_ms * 1000, t_end_s=20.0)
    h = r.ekf.health()
    assert h.horizon_s == pytest.approx(latency_ms * 1e-3)
    # only the fixes already in flight when the first late one arrives (one latency at 50 Hz) are lost
    assert 1 <= h.fix.stale <= latency_ms // 20 and h.fix.accepted > 900
    assert NEES_BAND[0] < r.nees.mean() < NEES_BAND[1], r.nees.mean()
    assert rms(r.pos_err) < 0.01 and not h.diverged and not h.starved


def test_the_horizon_grows_no_further_than_EKF_HORIZON_MAX_and_older_fixes_are_counted():
    tr = paper_truth()
    r = fly(tr, cfg(horizon_max_s=0.05), latency_us=80_000, t_end_s=3.0)
    h = r.ekf.health()
    assert h.horizon_s == 0.05
    assert h.fix.accepted == 0 and h.fix.stale > 90 and h.starved_fix


# --- gates, starvation, divergence -------------------------------------------------------------

def test_the_gate_rejects_a_1m_outlier_and_the_estimate_is_unaffected():
    tr = paper_truth()
    step = 1000                                               # t = 10 s
    clean = fly(tr, cfg(), t_end_s=12.0)
    bad = fly(tr, cfg(), outlier_step=step, t_end_s=12.0)
    assert bad.ekf.health().fix.rejected == clean.ekf.health().fix.rejected + 1
    tr_s = np.array([t for t, _ in bad.health])
    h = bad.health[int(np.searchsorted(tr_s, 10.05))][1]
    assert h.fix.rejected >= 1
    assert np.max(np.abs(bad.pos_err - clean.pos_err)) < 2e-3
    assert not bad.ekf.health().diverged


def test_starved_is_raised_when_the_fix_stops_and_not_before():
    tr = paper_truth()
    r = fly(tr, cfg(), fix_stop_s=8.0, t_end_s=12.0)
    tout = cfg().fix_timeout_s
    for t, h in r.health:
        if t < 8.0 + tout - 0.05:
            assert not h.starved, t
        if t > 8.0 + tout + 0.05:
            assert h.starved and h.starved_fix and not h.starved_imu, t


def test_a_corrupted_imu_accel_bias_step_raises_diverged():
    """Without the IMU bias-step test (EKF_IMU_BIAS = 0) the divergence tests of design.md §5.2
    catch the step; with it the step is named and re-learnt (tests/unit/test_imu_bias.py)."""
    tr = make_truth(20.0, seed=3, accel_bias_step=(10.0, np.array([2.0, -2.0, 2.0])))
    r = fly(tr, cfg(imu_bias=0), t_end_s=20.0)
    flags = [(t, h.diverged) for t, h in r.health]
    assert not any(d for t, d in flags if t < 10.0)
    assert any(d for t, d in flags if 10.0 < t < 12.0)


def test_a_permanent_fix_jump_is_rejected_then_the_position_is_reset_to_the_fix():
    # with re-anchoring off (EKF_EVP_JMP = 0): the reset path, what a jump the re-anchoring does
    # not take as a frame offset (one the barometer shares, say) still meets
    tr = paper_truth()
    jump = np.array([0.5, 0.0, 0.0])
    r = fly(tr, cfg(fix_jump_sd=0.0), fix_jump=(5.0, jump), t_end_s=12.0)
    h = r.ekf.health()
    assert h.resets == 1 and not h.diverged and not h.starved
    assert np.max(np.abs(r.pos_err[-100:] + jump)) < 0.03          # follows the new fix frame
    assert r.ekf.fix_reanchors() == []
    bad_r = [t for t, h in r.health if h.starved or h.diverged]
    assert bad_r and 5.0 < min(bad_r) and max(bad_r) < 6.0
    no_reset = fly(tr, cfg(fix_reset=0, fix_jump_sd=0.0), fix_jump=(5.0, jump), t_end_s=7.0)
    bad_n = [t for t, h in no_reset.health if h.starved or h.diverged]
    assert no_reset.ekf.health().resets == 0 and max(bad_n) > 6.9     # still rejecting without the reset


def _after(t0: float, v):
    v = np.asarray(v, dtype=float)
    return lambda t: v if t >= t0 else 0.0 * v


@pytest.mark.parametrize("jump", [(0.5, 0.0, 0.0), (0.0, -0.3, 0.4)])
def test_a_step_of_the_fix_is_re_anchored_and_the_state_does_not_jump(jump):
    # design.md §5.3: a step far outside the gate that stays put, with the IMU-propagated state and
    # the barometer (which does not move) against it, is the fix's frame moving: learnt, fused on
    tr = paper_truth()
    jump = np.array(jump)
    r = fly(tr, cfg(), fix_err=_after(5.0, jump), t_end_s=12.0)
    h = r.ekf.health()
    assert h.resets == 0 and not h.diverged and not h.starved
    assert not any(x.starved or x.diverged for _, x in r.health)
    (t_us, learnt, announced), = r.ekf.fix_reanchors()
    assert not announced and 5.0 < t_us * 1e-6 <= 5.0 + 0.02 * cfg().fix_jump_n + 0.01
    # to the state's error then and the mean of the confirming fixes' noise (about 1 cm)
    assert np.allclose(learnt, jump, atol=0.03) and np.allclose(r.ekf.fix_offset(), learnt)
    assert np.max(np.abs(r.pos_err)) < 0.03               # the true path, before and after the jump
    assert h.fix.accepted > 0.99 * (h.fix.accepted + h.fix.rejected) - cfg().fix_jump_n


def test_a_slow_drift_and_a_garbage_fix_are_not_re_anchored():
    tr = paper_truth()
    drift = fly(tr, cfg(), fix_err=lambda t: np.array([max(0.0, t - 5.0) * 0.5, 0.0, 0.0]), t_end_s=9.0)
    assert drift.ekf.fix_reanchors() == []
    assert any(x.starved or x.diverged or x.fix.rejected for _, x in drift.health)
    rng = np.random.default_rng(3)
    garbage = fly(tr, cfg(), fix_err=lambda t: rng.uniform(-100, 100, 3) if t >= 5.0 else np.zeros(3),
                  t_end_s=7.0)
    assert garbage.ekf.fix_reanchors() == []
    assert garbage.ekf.health().starved_fix                # rejected, then starved: as before


def test_a_vertical_step_the_barometer_shares_is_not_an_offset():
    tr = paper_truth()
    jump = np.array([0.0, 0.0, 0.5])
    shared = fly(tr, cfg(), fix_err=_after(5.0, jump), baro_err=_after(4.99, 0.5), t_end_s=7.0)
    assert shared.ekf.fix_reanchors() == []
    alone = fly(tr, cfg(), fix_err=_after(5.0, jump), t_end_s=7.0)
    assert len(alone.ekf.fix_reanchors()) == 1


def test_a_real_displacement_the_imu_saw_is_not_an_offset():
    # the vehicle at rest is moved 0.5 m in x within 0.2 s (62 m/s² peak, the IMU sees it) and the
    # fix follows the truth: the state moves with it, nothing is taken as an offset
    tr = make_truth(10.0, 2, stationary=True)
    t = tr.t_us * 1e-6
    tau = np.clip((t - 5.0) / 0.2, 0.0, 1.0)
    w = np.pi / 0.2
    dx = 0.25 * (1 - np.cos(np.pi * tau))
    on = (t > 5.0) & (t < 5.2)
    ax = np.where(on, 0.25 * w * w * np.cos(np.pi * tau), 0.0)
    R = np.array([quat_to_R(q) for q in tr.q])
    accel = tr.accel + np.einsum("nji,j->ni", R, np.array([1.0, 0.0, 0.0])) * ax[:, None]
    moved = dataclasses.replace(tr, accel=accel, fix=tr.fix + np.outer(dx, [1.0, 0.0, 0.0]),
                                p=tr.p + np.outer(dx, [1.0, 0.0, 0.0]))
    r = fly(moved, cfg(), t_end_s=8.0)
    assert r.ekf.fix_reanchors() == [] and r.ekf.health().resets == 0
    assert np.max(np.abs(r.pos_err[-100:])) < 0.03


def test_the_sources_reset_counter_re_anchors_at_once():
    tr = paper_truth()
    jump = np.array([0.3, 0.2, 0.0])
    r = fly(tr, cfg(), fix_err=_after(5.0, jump), fix_reset_counter=lambda t: 1 if t >= 5.0 else 0,
            t_end_s=8.0)
    (t_us, learnt, announced), = r.ekf.fix_reanchors()
    assert announced and abs(t_us * 1e-6 - 5.0) < 0.011 and np.allclose(learnt, jump, atol=0.05)
    assert r.ekf.health().fix.rejected == 0 and np.max(np.abs(r.pos_err)) < 0.03


def test_a_stuck_fix_is_failed_while_the_state_moves_and_never_reset_to():
    # design.md §5.3: 20 bit-identical fixes in a row while the IMU-propagated state moves more
    # than 3 sigma: failed as stuck, no longer fused (nor reset to: the height is the barometer's)
    tr = paper_truth()
    k5 = int(round(5.0e6 / DT_US))
    stuck = tr.fix.copy()
    stuck[k5:] = tr.fix[k5]
    r = fly(dataclasses.replace(tr, fix=stuck), cfg(), t_end_s=8.0)
    (unit, cause, t_us), = r.ekf.sensor_faults()
    assert (unit, cause) == ("vio", "stuck") and 5.3 < t_us * 1e-6 < 5.6
    h = r.ekf.health()
    assert h.resets == 0 and h.starved_fix and h.fix.rejected < 20      # none counted once failed
    # the same repeats with a noiseless fix at rest: the state does not move, nothing is failed
    rest = make_truth(8.0, 4, stationary=True)
    still = fly(dataclasses.replace(rest, fix=np.repeat(rest.p[:1], len(rest.p), 0)), cfg(), t_end_s=8.0)
    assert still.ekf.sensor_faults() == [] and not still.ekf.health().starved_fix


def test_starved_imu_is_raised_when_only_other_sensors_advance():
    tr = paper_truth()
    ekf = Navig8EKF(cfg())
    ekf.initialise(0, tr.p[0], tr.v[0], tr.q[0])
    for k in range(1, 11):
        ekf.predict(ImuSample(int(tr.t_us[k]), tr.gyro[k], tr.accel[k]))
    assert not ekf.health().starved_imu
    ekf.update_mag(MagSample(int(tr.t_us[20]), tr.mag[20]))
    assert ekf.health().starved_imu


def test_a_non_finite_imu_sample_is_dropped_and_a_nan_fix_is_rejected():
    tr = paper_truth()
    ekf = Navig8EKF(cfg())
    ekf.initialise(0, tr.p[0], tr.v[0], tr.q[0])
    for k in range(1, 20):
        gyro = np.array([np.nan, 0.0, 0.0]) if k == 10 else tr.gyro[k]
        ekf.predict(ImuSample(int(tr.t_us[k]), gyro, tr.accel[k]))
        ekf.update_mag(MagSample(int(tr.t_us[k]), tr.mag[k]))
    ekf.update_position(PositionFix(int(tr.t_us[19]), np.array([np.nan, 0.0, 0.0]), np.full(3, 1e-4)))
    for k in range(20, 25):
        ekf.predict(ImuSample(int(tr.t_us[k]), tr.gyro[k], tr.accel[k]))
    h = ekf.health()
    assert h.imu_rejected == 1 and h.fix.rejected == 1
    assert not h.diverged and np.all(np.isfinite(ekf.nav().pos_W))


def test_measurements_arriving_out_of_order_are_fused_at_their_stamps():
    tr = paper_truth()
    runs = []
    for swap in (False, True):
        ekf = Navig8EKF(cfg())
        ekf.initialise(0, tr.p[0], tr.v[0], tr.q[0])
        for k in range(1, 200):
            ekf.predict(ImuSample(int(tr.t_us[k]), tr.gyro[k], tr.accel[k]))
            mags = [MagSample(int(tr.t_us[k]), tr.mag[k])]
            if k % 2 == 1 and k > 1:
                mags.append(MagSample(int(tr.t_us[k - 1]), tr.mag[k - 1]))  # late by one step
                mags = mags[::-1] if swap else mags
            elif k % 2 == 0:
                mags = []                                                     # held back one step
            for m in mags:
                ekf.update_mag(m)
        runs.append(ekf.nav())
    np.testing.assert_allclose(runs[0].q_WB, runs[1].q_WB, atol=1e-14)


# --- alignment ----------------------------------------------------------------------------------

def test_stationary_alignment_recovers_gyro_bias_and_attitude():
    tr = make_truth(1.0, seed=5, stationary=True)
    ekf = Navig8EKF(cfg())
    imu = [ImuSample(int(t), g, a) for t, g, a in zip(tr.t_us, tr.gyro, tr.accel)]
    mag = [MagSample(int(t), m) for t, m in zip(tr.t_us, tr.mag)]
    ekf.align(imu, mag, pos_W=tr.fix[-1])
    nav = ekf.nav()
    assert np.max(np.abs(nav.gyro_bias - tr.bg[-1])) < 1e-3          # 3σ of a 100-sample mean
    tilt_bound = 0.05 * np.sqrt(2) / G + 2e-3                         # turn-on accel bias / g
    e = np.array(nav.euler) - np.array(euler_from_quat(tr.q[-1]))
    assert abs(e[0]) < tilt_bound and abs(e[1]) < tilt_bound
    assert abs(e[2]) < 0.02
    dx = ekf.error_state(tr.p[-1], tr.v[-1], tr.q[-1], tr.bg[-1], tr.ba[-1])
    assert abs(dx[14]) < 0.01                                          # vertical accel bias from |f|
    assert ekf.nees(tr.p[-1], tr.v[-1], tr.q[-1], tr.bg[-1], tr.ba[-1]) < chi2.ppf(0.999, 15)


def test_alignment_refuses_too_short_a_window():
    tr = make_truth(0.3, seed=5, stationary=True)
    ekf = Navig8EKF(cfg())
    with pytest.raises(ValueError):
        ekf.align([ImuSample(int(t), g, a) for t, g, a in zip(tr.t_us, tr.gyro, tr.accel)],
                  [MagSample(int(t), m) for t, m in zip(tr.t_us, tr.mag)])


# --- backends, config, outputs -----------------------------------------------------------------

def test_numba_fast_path_matches_the_filterpy_reference():
    tr = paper_truth()
    a = fly(tr, cfg(), t_end_s=3.0)
    b = fly(tr, cfg(backend="filterpy", baro_mode=2), t_end_s=3.0)
    c = fly(tr, cfg(baro_mode=2), t_end_s=3.0)
    np.testing.assert_allclose(b.ekf.kf.P, c.ekf.kf.P, rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(b.ekf._xn, c.ekf._xn, rtol=0, atol=1e-10)
    assert b.ekf.health().baro.accepted == c.ekf.health().baro.accepted > 90
    assert a.ekf.health().fix.accepted == c.ekf.health().fix.accepted


def test_config_comes_from_the_estimator_parameters():
    store = ParamStore(load_schema(), None, persist=False)
    for name in PARAM_NAMES.values():
        assert name in store and len(name) <= 16
    store.set("EKF_FIX_GATE", 0.999)
    c = EkfConfig.from_params(store, MAG_W, G)
    assert c.fix_gate_p == pytest.approx(0.999) and c.gyro_noise == pytest.approx(0.003)
    assert c.accel_noise == pytest.approx(0.03) and c.mag_noise == pytest.approx(0.003)
    with pytest.raises(TypeError):
        c.replace(no_such_field=1.0)


def test_nav_outputs_bias_corrected_rates_and_inertial_acceleration():
    r = nominal_run()
    tr = paper_truth()
    nav = r.ekf.nav()
    k = len(tr.t_us) - 1
    assert nav.time_us == tr.t_us[k]
    np.testing.assert_allclose(nav.omega_B, tr.gyro[k] - nav.gyro_bias)
    assert np.max(np.abs(nav.omega_B - tr.omega[k])) < 0.015           # gyro noise 0.003, 5σ
    assert np.max(np.abs(nav.accel_W - tr.a[k])) < 0.2                 # accel noise 0.03, tilt
    assert np.linalg.norm(nav.q_WB) == pytest.approx(1.0)
    np.testing.assert_allclose(nav.euler, euler_from_quat(nav.q_WB), atol=1e-12)
    acc = quat_to_R(nav.q_WB) @ (tr.accel[k] - nav.accel_bias) - np.array([0.0, 0.0, G])
    np.testing.assert_allclose(nav.accel_W, acc, atol=1e-12)


def test_health_is_frozen_and_complete():
    h = nominal_run().ekf.health()
    f = nominal_run().ekf.flags()
    assert (f.diverged, f.starved, f.reason) == (h.diverged, h.starved, h.diverged_reason)
    assert nominal_run().ekf.health() is h                              # cached until the next input
    assert isinstance(h, EkfHealth)
    with pytest.raises(dataclasses.FrozenInstanceError):
        h.diverged = True
    assert h.cov_diag.shape == (15,) and np.all(h.cov_diag > 0)
    assert h.fix.test_ratio < 1.0 and h.fix.since_accept_s <= 0.04
    assert abs(h.baro_offset_m - 0.3) < 0.05                            # learnt against the fix


def test_advancing_the_delayed_filter_ahead_after_a_step_changes_nothing_bit_for_bit():
    # the autopilot runs the next step's delayed-filter work right after answering the plant
    # (Navig8EKF.advance_ahead); the outputs of every step and the filter must be exactly those
    # of the plain sequence (fix 10 ms late, every 2nd step; mag every step; baro every 2nd)
    tr = paper_truth()
    outs = []
    for ahead in (False, True):
        ekf = Navig8EKF(cfg())
        k0 = 100
        ekf.initialise(int(tr.t_us[k0]), tr.p[k0], tr.v[k0], tr.q[k0])
        navs = []
        for k in range(k0 + 1, k0 + 600):
            t = int(tr.t_us[k])
            ekf.predict(ImuSample(t, tr.gyro[k], tr.accel[k]))
            ekf.update_mag(MagSample(t, tr.mag[k]))
            if (k - 1) % 2 == 0:
                ekf.update_position(PositionFix(int(tr.t_us[k - 1]), tr.fix[k - 1], np.full(3, 1e-4)))
            if k % 2 == 0:
                ekf.update_baro(BaroSample(t, float(tr.baro[k]), 1000.0))
            n = ekf.nav()
            st = ekf.status()
            navs.append(np.concatenate([n.pos_W, n.vel_W, n.q_WB, n.gyro_bias, n.accel_bias, st.cov_diag,
                                        [st.fix_ratio, st.mag_ratio]]))
            if ahead and k < k0 + 599:  # (not after the last: it would be one delayed step further)
                ekf.advance_ahead()
        outs.append((np.array(navs), ekf.kf.P.copy(), ekf._xn.copy(), ekf.health().fix.accepted))
    (a, Pa, xa, na), (b, Pb, xb, nb) = outs
    assert np.array_equal(a, b, equal_nan=True) and na == nb > 250
    assert np.array_equal(Pa, Pb) and np.array_equal(xa, xb)


def test_heading_sd_is_the_world_z_part_of_the_attitude_covariance():
    """Level: the heading σ is body z's. Pitched 90° nose up, body x points down the world z
    axis, so the heading σ is body x's; a tilted P gives uᵀPu with u = Rᵀ e_z (design.md §5.3)."""
    ekf = Navig8EKF(cfg())
    ekf.initialise(0, np.zeros(3), np.zeros(3), quat_from_euler(0.0, 0.0, 0.7))
    P = ekf.kf.P
    P[6:9, 6:9] = np.diag([1e-4, 4e-4, 9e-4])
    assert ekf.heading_sd() == pytest.approx(0.03, rel=1e-12)
    ekf.initialise(0, np.zeros(3), np.zeros(3), quat_from_euler(0.0, -np.pi / 2, 0.3))
    ekf.kf.P[6:9, 6:9] = np.diag([1e-4, 4e-4, 9e-4])
    assert ekf.heading_sd() == pytest.approx(0.01, rel=1e-9)
    q = quat_from_euler(0.2, 0.3, -1.0)
    ekf.initialise(0, np.zeros(3), np.zeros(3), q)
    A = np.array([[2.0, 0.3, -0.1], [0.3, 1.0, 0.2], [-0.1, 0.2, 3.0]]) * 1e-4
    ekf.kf.P[6:9, 6:9] = A
    u = quat_to_R(q).T @ np.array([0.0, 0.0, 1.0])
    assert ekf.heading_sd() == pytest.approx(np.sqrt(u @ A @ u), rel=1e-12)


def test_the_heading_bench_projects_the_body_error_onto_world_z():
    """bench/heading_limit.heading_error is e_zᵀ R δθ at the true Euler angles: a body-side
    rotation δθ about Rᵀ e_z is a pure heading change of |δθ|."""
    import importlib.util
    from pathlib import Path
    spec = importlib.util.spec_from_file_location(
        "heading_limit", Path(__file__).resolve().parents[2] / "bench" / "heading_limit.py")
    hl = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hl)
    euler = np.array([[0.2, 0.3, -1.0], [0.0, 0.0, 0.5], [-0.4, 0.1, 2.0]])
    d = []
    for phi, theta, psi in euler:
        u = R_from_euler(phi, theta, psi).T @ np.array([0.0, 0.0, 1.0])
        d.append(0.01 * u)
    assert hl.heading_error(np.array(d), euler) == pytest.approx([0.01, 0.01, 0.01], rel=1e-12)
    e_x = np.tile([1e-3, 0.0, 0.0], (3, 1))                 # body x: heading only through the pitch
    assert hl.heading_error(e_x, euler) == pytest.approx(-1e-3 * np.sin(euler[:, 1]), rel=1e-12)
