"""Wind models (sitl.wind, sitl.wind.paper, sitl.wind.dryden; design.md §3.5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.model.airframe import ConfigError
from autopilot.model.frames import R_from_euler
from autopilot.model.sim_config import load_sim_config
from sitl.wind import WIND_MODELS, WindParams, drag_force_B, make_wind
from sitl.wind.dryden import (
    FT_M,
    dryden_scales,
    first_order_coeffs,
    second_order_coeffs,
    second_order_update,
)

LEVEL = np.eye(3)
ZERO = np.zeros(3)


@pytest.fixture(scope="module")
def cfg() -> dict:
    return load_sim_config()["wind"]


def run(model, times_s, pos_W=(0.0, 0.0, 5.0), vel_W=ZERO, R_WB=LEVEL):
    """Drive a model over ``times_s``; return forces (N, 3), winds (N, 3), speeds, azimuths."""
    pos_W = np.asarray(pos_W, dtype=float)
    F, W, V, az = [], [], [], []
    for t in times_s:
        f, w = model.update(float(t), pos_W, vel_W, R_WB)
        F.append(f)
        W.append(w)
        V.append(model.last_speed)
        az.append(model.last_azimuth)
    return np.array(F), np.array(W), np.array(V), np.array(az)


def link_times(duration_s: float, dt_us: int) -> np.ndarray:
    """Step times as the plant makes them: integer microseconds over 1e6."""
    return np.arange(0, round(duration_s * 1e6) + 1, dt_us) / 1e6


# --- the paper's model ---------------------------------------------------------------------

def test_paper_wind_stays_within_its_2p1_to_5_envelope_over_a_long_run(cfg):
    _, W, V, _ = run(make_wind("paper", cfg, 1), link_times(3600.0, 10_000))   # 1 h at 100 Hz, h = h0
    assert V.min() >= 2.1 - 1e-12 and V.max() <= 5.0 + 1e-12
    assert V.min() < 2.2 and V.max() > 4.99                  # and it uses the envelope (Fig. 9)
    assert np.allclose(np.hypot(W[:, 0], W[:, 1]), V) and np.all(W[:, 2] == 0.0)


def test_paper_wind_below_h0_is_the_power_law_times_the_envelope(cfg):
    p = WindParams.from_section(cfg)
    t = link_times(600.0, 10_000)
    for h in (1.0, 0.1, -0.5):                               # below 0.1 m the profile is clamped
        _, _, V, _ = run(make_wind("paper", cfg, 4), t, pos_W=(0, 0, h))
        V_h = p.V0 * (max(h, p.h_min) / p.h0) ** p.P
        ratio = V / V_h
        assert ratio.min() >= p.gust_min_ratio - 1e-12 and ratio.max() <= 1.0 + 1e-12


def test_paper_azimuth_only_increases_in_discrete_random_steps_below_one_rad(cfg):
    p = WindParams.from_section(cfg)
    t = link_times(1000.0, 10_000)
    _, _, _, az = run(make_wind("paper", cfg, 2), t)
    step = np.diff(az)
    assert np.all(step >= 0.0)                               # the wind turns one way only (oddity kept)
    jumps = np.nonzero(step)[0] + 1
    assert len(jumps) == int(1000.0 / p.azimuth_interval)    # one step per interval
    assert np.allclose(t[jumps] % p.azimuth_interval, 0.0, atol=1e-9)
    assert np.all(step[jumps - 1] > 0.0) and np.all(step[jumps - 1] < 1.0)
    assert az[0] == p.azimuth0


def test_paper_wind_field_does_not_depend_on_the_step_size(cfg):
    coarse = run(make_wind("paper", cfg, 9), link_times(200.0, 10_000))
    fine = run(make_wind("paper", cfg, 9), link_times(200.0, 2_000))
    assert np.array_equal(coarse[2], fine[2][::5]) and np.array_equal(coarse[3], fine[3][::5])


def test_paper_force_stays_below_one_newton_and_0p74_n_level(cfg):
    p = WindParams.from_section(cfg)
    model = make_wind("paper", cfg, 3)
    rng = np.random.default_rng(0)
    worst = 0.0
    for k in range(5000):
        phi, theta, psi = rng.uniform(-math.pi / 2, math.pi / 2, 3) * (1, 1, 2)
        f, _ = model.update(0.05 * k, np.array([0, 0, 5.0]), ZERO, R_from_euler(phi, theta, psi))
        worst = max(worst, float(np.linalg.norm(f)))
        assert f[2] == 0.0
    bound = p.A * p.V0 ** 2 * math.hypot(p.S_lateral, p.S_front)
    assert worst <= bound + 1e-12 and bound < 1.0
    level = run(make_wind("paper", cfg, 3), link_times(600.0, 50_000))[0]
    assert np.linalg.norm(level, axis=1).max() <= p.A * p.V0 ** 2 * max(p.S_front, p.S_lateral) + 1e-12
    assert p.A * p.V0 ** 2 * p.S_front == pytest.approx(0.7356, abs=1e-4)     # "at most about 0.7 N"


@pytest.mark.parametrize("psi", [math.pi / 2, -math.pi / 2])
def test_paper_force_vanishes_at_heading_plus_minus_90_deg(cfg, psi):
    F, _, V, _ = run(make_wind("paper", cfg, 5), link_times(60.0, 100_000), R_WB=R_from_euler(0.0, 0.0, psi))
    assert V.min() > 2.0
    assert np.abs(F).max() < 1e-15                           # the cos ψ oddity, kept


def test_paper_force_ignores_the_vehicle_velocity(cfg):
    t = link_times(30.0, 10_000)
    still = run(make_wind("paper", cfg, 6), t)[0]
    moving = run(make_wind("paper", cfg, 6), t, vel_W=np.array([3.0, -2.0, 1.0]))[0]
    assert np.array_equal(still, moving)


# --- paper-physical ------------------------------------------------------------------------

def test_paper_physical_vehicle_moving_with_the_wind_feels_no_force(cfg):
    R = R_from_euler(0.2, -0.3, 1.0)
    # a vehicle carried by the wind (its velocity = the wind the reference model reports)
    reference = make_wind("paper-physical", cfg, 7)
    carried = make_wind("paper-physical", cfg, 7)
    for t in link_times(60.0, 10_000):
        _, w = reference.update(float(t), np.array([0.0, 0.0, 5.0]), ZERO, R)
        f, w2 = carried.update(float(t), np.array([0.0, 0.0, 5.0]), w, R)
        assert np.array_equal(w, w2) and not f.any()


def test_paper_physical_equals_paper_level_at_rest_with_heading_zero(cfg):
    t = link_times(120.0, 10_000)
    paper = run(make_wind("paper", cfg, 8), t)
    physical = run(make_wind("paper-physical", cfg, 8), t)
    assert np.allclose(paper[0], physical[0], rtol=1e-12, atol=1e-15)
    assert np.array_equal(paper[1], physical[1])


def test_paper_physical_force_is_the_rotated_drag_and_does_not_vanish_at_90_deg(cfg):
    p = WindParams.from_section(cfg)
    R = R_from_euler(0.0, 0.0, math.pi / 2)
    f, w = make_wind("paper-physical", cfg, 5).update(0.0, np.array([0, 0, 5.0]), ZERO, R)
    assert np.linalg.norm(f) > 0.5
    # wind along W x seen from a nose-west vehicle blows from its right: -y in B
    assert w[0] == pytest.approx(5.0) and f[1] < 0 and abs(f[0]) < 1e-12
    assert f[1] == pytest.approx(-p.A * p.S_lateral * 25.0)


def test_physical_drag_opposes_motion_in_still_air():
    A, areas = 0.613, np.array([0.05, 0.05, 0.05])
    R = R_from_euler(0.3, -0.2, 2.0)
    v = np.array([2.0, -1.0, 0.5])
    f_W = R @ drag_force_B(A, areas, ZERO, v, R)
    assert np.allclose(f_W, -A * 0.05 * np.linalg.norm(v) * v)


# --- determinism ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", WIND_MODELS)
def test_same_seed_gives_bit_identical_wind(cfg, name):
    t = link_times(60.0, 10_000)
    kw = dict(pos_W=(0.3, -0.2, 2.0), vel_W=np.array([0.4, 0.1, -0.1]), R_WB=R_from_euler(0.1, 0.2, 0.3))
    a = run(make_wind(name, cfg, 11), t, **kw)
    b = run(make_wind(name, cfg, 11), t, **kw)
    ss = np.random.SeedSequence(11)
    c = run(make_wind(name, cfg, ss), t, **kw)
    d = run(make_wind(name, cfg, ss), t, **kw)                # reusing the SeedSequence is safe
    for x, y, z, u in zip(a, b, c, d):
        assert np.array_equal(x, y) and np.array_equal(z, u)


@pytest.mark.parametrize("name", ["paper", "paper-physical", "dryden"])
def test_different_seed_gives_different_wind(cfg, name):
    t = link_times(60.0, 10_000)
    a = run(make_wind(name, cfg, 1), t, pos_W=(0, 0, 2.0))
    b = run(make_wind(name, cfg, 2), t, pos_W=(0, 0, 2.0))
    assert not np.array_equal(a[1], b[1])


# --- Dryden -------------------------------------------------------------------------------

def test_dryden_scales_follow_mil_hdbk_1797_low_altitude_forms():
    L_u, L_v, L_w, s_uv, s_w = dryden_scales(100 * FT_M, w20=10.0, sigma=None)
    k = 0.177 + 0.000823 * 100
    assert L_w == pytest.approx(100 * FT_M) and L_v == L_u
    assert L_u == pytest.approx(100 / k ** 1.2 * FT_M)
    assert s_w == pytest.approx(1.0) and s_uv == pytest.approx(1.0 / k ** 0.4)
    assert dryden_scales(0.5, 10.0, None) == dryden_scales(10 * FT_M, 10.0, None)   # clamped at 10 ft
    assert dryden_scales(2.0, 10.0, 0.7)[3:] == (0.7, 0.7)


@pytest.mark.parametrize("x", [1e-7, 1e-4, 0.01, 0.099, 0.101, 0.3, 2.0, 10.0])
def test_dryden_discretisation_preserves_the_stationary_covariance(x):
    # P = Φ P Φᵀ + Q_d with P = [[1/2, 1/4], [1/4, 1/4]] (unit output variance), and the
    # first-order step a² + b² = 1: exact for any dt/τ, in particular across the series switch.
    e, _, l11, l21, l22 = second_order_coeffs(x)
    Phi = e * np.array([[1.0, 0.0], [x, 1.0]])
    L = np.array([[l11, 0.0], [l21, l22]])
    P = np.array([[0.5, 0.25], [0.25, 0.25]])
    assert np.allclose(Phi @ P @ Phi.T + L @ L.T, P, rtol=0, atol=1e-15)
    c = np.array([math.sqrt(3.0), 1.0 - math.sqrt(3.0)])
    assert c @ P @ c == pytest.approx(1.0, abs=1e-15)
    a, b = first_order_coeffs(x)
    assert a * a + b * b == pytest.approx(1.0, abs=1e-15)


def test_incomplete_gammas_are_accurate_on_both_sides_of_the_series_switch():
    from scipy.special import gamma, gammainc

    from sitl.wind.dryden import _lower_gammas

    for y in np.logspace(-8, 1.5, 400):
        got = _lower_gammas(float(y))
        want = [gammainc(n, y) * gamma(n) for n in (1, 2, 3)]
        assert np.allclose(got, want, rtol=1e-13, atol=0.0), y


def _simulate_unit_filters(dt: float, tau: float, n_filters: int, burn_s: float, keep_s: float,
                           rng: np.random.Generator):
    """Vectorised run of the model's own step functions from a zero state (no head start)."""
    a, b = first_order_coeffs(dt / tau)
    c2 = second_order_coeffs(dt / tau)
    u = np.zeros(n_filters)
    x1 = np.zeros(n_filters)
    x2 = np.zeros(n_filters)
    U, Y = [], []
    for k in range(round((burn_s + keep_s) / dt)):
        n = rng.standard_normal((3, n_filters))
        u = a * u + b * n[0]
        x1, x2 = second_order_update(x1, x2, c2, n[1], n[2])
        if k * dt >= burn_s:
            U.append(u)
            Y.append(math.sqrt(3.0) * x1 + (1.0 - math.sqrt(3.0)) * x2)
    return np.array(U), np.array(Y)


@pytest.mark.parametrize("tau", [0.1, 0.5])
@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_dryden_sigma_matches_within_5_percent_at_two_time_steps(dt, tau):
    # 2000 independent unit-σ filters (the model scales them by σ at the output), 8 τ of
    # burn-in from rest, 20 τ kept: ~4e4 independent samples, a standard error of ~0.4 %.
    U, Y = _simulate_unit_filters(dt, tau, 2000, 8 * tau, 20 * tau, np.random.default_rng(42))
    assert abs(np.std(U) - 1.0) < 0.05 and abs(np.std(Y) - 1.0) < 0.05
    assert abs(np.std(U) - 1.0) < 0.02 and abs(np.std(Y) - 1.0) < 0.02   # measured: within 0.5 %


def test_dryden_filters_have_the_dryden_correlation():
    # first order: R(s)/σ² = e^{-s/τ}; second order (MIL-F-8785C v, w): (1 - s/(2τ)) e^{-s/τ}
    dt, tau = 0.01, 0.5
    U, Y = _simulate_unit_filters(dt, tau, 2000, 4 * tau, 10 * tau, np.random.default_rng(3))
    for lag_tau in (0.5, 1.0, 2.0):
        lag = round(lag_tau * tau / dt)
        r_u = np.mean(U[lag:] * U[:-lag]) / np.mean(U * U)
        r_y = np.mean(Y[lag:] * Y[:-lag]) / np.mean(Y * Y)
        assert r_u == pytest.approx(math.exp(-lag_tau), abs=0.02)
        assert r_y == pytest.approx((1.0 - lag_tau / 2.0) * math.exp(-lag_tau), abs=0.02)


@pytest.mark.parametrize("dt_us", [10_000, 2_000])
def test_dryden_model_output_sigma_within_5_percent_at_two_time_steps(cfg, dt_us):
    # The whole DrydenWind.update (not only its filter steps) with a requested σ of 0.5 m/s, at
    # the 100 Hz link and at 500 Hz: a model whose driving noise is not scaled with 1/√dt (or
    # is discretised inexactly) gives a σ that moves with dt, by √5 between these two. The
    # vehicle flies at 160 m/s into the mean wind so the time constants are short (airspeed
    # ~178 m/s: τ_u ≈ 0.13 s, τ_v ≈ 0.13 s, τ_w ≈ 0.017 s, i.e. dt/τ_w ≈ 0.58 and 0.12): 240 s
    # hold ~900 τ_u, a standard error of σ_u of ~1.2 % (measured over seeds 7-10: within 3.1 %).
    sigma = 0.5
    c = dict(cfg, dryden_mean=20.0, dryden_sigma=sigma, mean_azimuth=0.0)
    model = make_wind("dryden", c, 7)
    _, W, _, _ = run(model, link_times(240.0, dt_us), pos_W=(0.0, 0.0, 10 * FT_M),
                     vel_W=np.array([-160.0, 0.0, 0.0]))
    mean = c["dryden_mean"] * (10 / 20) ** c["P"]                  # along W x
    assert W[:, 0].mean() == pytest.approx(mean, abs=0.05 * sigma)
    std = np.std(W, axis=0)
    assert np.all(np.abs(std / sigma - 1.0) < 0.05), std / sigma


def test_dryden_model_adds_the_mean_wind_and_has_the_mil_intensities(cfg):
    # The whole model at 10 ft in a strong wind (short time constants, so 600 s is long):
    # τ_u = L_u / V ≈ 1.3 s, τ_w ≈ 0.17 s. Standard errors over T: of a mean, σ sqrt(2 τ_int / T)
    # with the integral time scale τ_int = τ (u) or τ/2 (v, w); of a σ, about σ sqrt(τ_int / T).
    # Bounds are 4 standard errors (u, v σ: ~3.7 % each -> 15 %; w: ~1.2 % -> 6 %).
    c = dict(cfg, dryden_mean=20.0, dryden_sigma=None)
    p = WindParams.from_section(c)
    h, T = 10 * FT_M, 600.0
    _, W, _, _ = run(make_wind("dryden", c, 21), link_times(T, 10_000), pos_W=(0.0, 0.0, h))
    L_u, _, _, s_uv, s_w = dryden_scales(h, p.dryden_mean, None)
    mean = p.dryden_mean * (h / (20 * FT_M)) ** p.P               # along mean_azimuth = W x
    tau_u = L_u / mean
    assert W[:, 0].mean() == pytest.approx(mean, abs=4 * s_uv * math.sqrt(2 * tau_u / T))
    assert abs(W[:, 1].mean()) < 4 * s_uv * math.sqrt(tau_u / T)
    assert np.std(W[:, 0]) == pytest.approx(s_uv, rel=0.15)
    assert np.std(W[:, 1]) == pytest.approx(s_uv, rel=0.15)
    assert np.std(W[:, 2]) == pytest.approx(s_w, rel=0.06)


def test_dryden_fixed_sigma_overrides_the_handbook_intensities(cfg):
    c = dict(cfg, dryden_mean=20.0, dryden_sigma=0.5)
    _, W, _, _ = run(make_wind("dryden", c, 22), link_times(600.0, 10_000), pos_W=(0.0, 0.0, 10 * FT_M))
    assert np.std(W[:, 2]) == pytest.approx(0.5, rel=0.06)
    assert np.std(W[:, 0]) == pytest.approx(0.5, rel=0.15)


# --- discrete gust, factory ---------------------------------------------------------------

def test_gust_is_a_repeating_one_minus_cos_pulse_on_the_mean_wind(cfg):
    c = dict(cfg, dryden_mean=0.0, gust_start=1.0, gust_duration=2.0, gust_period=10.0,
             gust_amplitude=4.0, gust_azimuth=math.pi / 2)
    model = make_wind("gust", c, 0)
    def wind_at(t):
        return model.update(t, np.array([0.0, 0.0, 2.0]), ZERO, LEVEL)[1]
    assert np.allclose(wind_at(0.5), 0.0)
    assert np.allclose(wind_at(2.0), [0.0, 4.0, 0.0])          # peak at mid-gust, toward +y
    assert np.allclose(wind_at(1.5), [0.0, 2.0, 0.0])
    assert np.allclose(wind_at(5.0), 0.0, atol=1e-12)
    assert np.allclose(wind_at(12.0), [0.0, 4.0, 0.0])         # repeats every period
    f, _ = model.update(12.0, np.array([0.0, 0.0, 2.0]), ZERO, LEVEL)
    assert f[1] > 0.0 and model.last_speed == pytest.approx(4.0)
    assert model.last_azimuth == pytest.approx(math.pi / 2)


def test_none_is_zero(cfg):
    f, w = make_wind("none", cfg, 0).update(1.0, np.array([0, 0, 1.0]), ZERO, LEVEL)
    assert not f.any() and not w.any()


def test_make_wind_rejects_unknown_models_and_bad_settings(cfg):
    with pytest.raises(ConfigError):
        make_wind("hurricane", cfg, 0)
    with pytest.raises(ConfigError):
        make_wind("paper", dict(cfg, bogus=1.0), 0)
    with pytest.raises(ConfigError):
        make_wind("paper", {k: v for k, v in cfg.items() if k != "V0"}, 0)
    with pytest.raises(ConfigError):
        make_wind("paper", dict(cfg, gust_fall_time=20.0), 0)


@pytest.mark.parametrize("name", WIND_MODELS)
def test_time_going_back_does_not_fail_and_stays_in_the_envelope(cfg, name):
    model = make_wind(name, cfg, 3)
    times = np.concatenate([link_times(30.0, 10_000), link_times(30.0, 10_000)])   # a plant reset at 30 s
    F, W, V, az = run(model, times)
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(W))
    if name == "paper":
        assert V.min() >= 2.1 - 1e-12 and V.max() <= 5.0 + 1e-12 and np.all(np.diff(az) >= 0.0)
