"""Plant sensor suite (sitl.sensors; design.md §3.6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.model.airframe import ConfigError
from autopilot.model.datatypes import TruthState
from autopilot.model.frames import frd_from_b, quat_from_euler, quat_to_R, w_from_ned
from autopilot.model.geo import Home
from autopilot.model.sim_config import load_sim_config
from sitl.sensors import _rotate_into_body, isa_pressure_hpa, make_sensors

G = 9.81
STEP_US = 10_000                      # the 100 Hz link


@pytest.fixture(scope="module")
def sim() -> dict:
    return load_sim_config()


def truth_at(time_us: int, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0),
             omega=(0.0, 0.0, 0.0)) -> TruthState:
    return TruthState(time_us, np.array(pos, dtype=float), np.array(vel, dtype=float),
                      quat_from_euler(*euler), np.array(omega, dtype=float), np.zeros(3))


def moving_truth(time_us: int) -> TruthState:
    """A vehicle on a smooth 3-D path, so that stale samples are recognisable."""
    t = time_us / 1e6
    return truth_at(time_us, pos=(math.sin(t), 2.0 * t, 1.0 + 0.5 * t * t), vel=(math.cos(t), 2.0, t),
                    euler=(0.1 * t, -0.05 * t, 0.3 * t), omega=(0.2, -0.1, 0.3 * t))


REST_F = np.array([0.0, 0.0, G])


def collect(suite, n_steps: int, truth_fn=lambda t: truth_at(t), step_us: int = STEP_US, f_B=REST_F):
    out = []
    for k in range(n_steps):
        t = k * step_us
        out.append(suite.measure(t, truth_fn(t), f_B))
    return out


# --- truth, frames, noiseless ----------------------------------------------------------------

def test_noiseless_accelerometer_at_rest_level_reads_plus_g_in_B_and_minus_g_frd(sim):
    suite = make_sensors(dict(sim["sensors"], noiseless=True), sim["home"], 0)
    imu = suite.measure(0, truth_at(0), REST_F)[0]
    assert np.array_equal(imu.accel_B, [0.0, 0.0, G])
    assert np.array_equal(frd_from_b(imu.accel_B), [0.0, 0.0, -G])
    assert np.array_equal(imu.gyro_B, [0.0, 0.0, 0.0])


def test_noiseless_sensors_return_exact_truth_at_every_sensor(sim):
    cfg = dict(sim["sensors"], noiseless=True, gps_enabled=True)
    suite = make_sensors(cfg, sim["home"], 0)
    home = Home(**sim["home"])
    field_W = w_from_ned(cfg["mag_field_ned"])
    for k, (imu, mag, baro, fix, gps) in enumerate(collect(suite, 50, moving_truth)):
        tr = moving_truth(k * STEP_US)
        assert np.array_equal(imu.gyro_B, tr.omega_B) and np.array_equal(imu.accel_B, REST_F)
        assert np.allclose(mag.field_B, quat_to_R(tr.q_WB).T @ field_W, atol=1e-15)
        if baro is not None:
            assert baro.alt_m == tr.pos_W[2]
            assert baro.pressure_hpa == isa_pressure_hpa(home.alt_m + tr.pos_W[2])
        if fix is not None:                                    # no latency when noiseless
            assert fix.time_us == k * STEP_US and np.array_equal(fix.pos_W, tr.pos_W)
            assert np.allclose(fix.var_m2, cfg["fix_noise"] ** 2)
        if gps is not None:
            n, e, d = home.to_local(gps.lat_deg, gps.lon_deg, gps.alt_m)
            assert np.allclose(w_from_ned([n, e, d]), tr.pos_W, atol=1e-6)
            assert np.array_equal(gps.vel_W, tr.vel_W)


def test_level_heading_zero_magnetometer_reads_the_field_in_b(sim):
    suite = make_sensors(dict(sim["sensors"], noiseless=True), sim["home"], 0)
    mag = suite.measure(0, truth_at(0), REST_F)[1]
    n, e, d = sim["sensors"]["mag_field_ned"]
    assert np.allclose(frd_from_b(mag.field_B), [n, e, d], atol=1e-15)     # FRD = NED when level, north


def test_body_rotation_helper_matches_the_rotation_matrix():
    rng = np.random.default_rng(1)
    for _ in range(100):
        q = quat_from_euler(*rng.uniform(-3, 3, 3))
        v = rng.normal(size=3)
        assert np.allclose(_rotate_into_body(q, v), quat_to_R(q).T @ v, atol=1e-14)


def test_isa_pressure_at_sea_level_home_and_tropopause():
    assert isa_pressure_hpa(0.0) == pytest.approx(1013.25)
    assert isa_pressure_hpa(11000.0) == pytest.approx(226.32, abs=0.05)
    assert isa_pressure_hpa(1111.0) == pytest.approx(886.7, abs=0.1)


# --- noise and biases ----------------------------------------------------------------------

def test_noise_standard_deviations_match_the_config_within_5_percent(sim):
    cfg = dict(sim["sensors"], gps_enabled=True, gps_rate_hz=100)
    suite = make_sensors(cfg, sim["home"], 5)
    home = Home(**sim["home"])
    tr = truth_at(0, pos=(1.0, -2.0, 3.0), euler=(0.2, -0.1, 1.0), omega=(0.1, 0.2, -0.3))
    field_B = quat_to_R(tr.q_WB).T @ w_from_ned(cfg["mag_field_ned"])
    gyro, accel, mag, baro, fix, gps_p, gps_v = [], [], [], [], [], [], []
    for k in range(20000):
        t = k * STEP_US
        imu, m, b, f, g = suite.measure(t, TruthState(t, tr.pos_W, tr.vel_W, tr.q_WB, tr.omega_B, tr.accel_W),
                                        REST_F)
        gyro.append(imu.gyro_B - tr.omega_B - suite.gyro_bias)       # remove the current bias
        accel.append(imu.accel_B - REST_F - suite.accel_bias)
        mag.append(m.field_B - field_B)
        if b is not None:
            baro.append(b.alt_m - tr.pos_W[2] - suite.baro_drift)
        if f is not None:
            fix.append(f.pos_W - tr.pos_W)
        gps_p.append(w_from_ned(home.to_local(g.lat_deg, g.lon_deg, g.alt_m)) - tr.pos_W)
        gps_v.append(g.vel_W - tr.vel_W)
    checks = [(gyro, cfg["gyro_noise"]), (accel, cfg["accel_noise"]), (mag, cfg["mag_noise"]),
              (baro, cfg["baro_noise"]), (fix, cfg["fix_noise"]),
              (np.array(gps_p)[:, :2], cfg["gps_noise"]), (np.array(gps_p)[:, 2], cfg["gps_noise_v"]),
              (gps_v, cfg["gps_vel_noise"])]
    for samples, sigma in checks:
        s = np.std(np.asarray(samples), axis=0)
        assert np.all(np.abs(s / sigma - 1.0) < 0.05), (sigma, s)
        assert np.all(np.abs(np.mean(np.asarray(samples), axis=0)) < 0.05 * sigma)


def test_turn_on_bias_is_uniform_within_bias0_per_axis(sim):
    cfg = sim["sensors"]
    suites = [make_sensors(cfg, sim["home"], s) for s in range(3000)]
    g = np.array([s.gyro_bias for s in suites])
    a = np.array([s.accel_bias for s in suites])
    for b, b0 in ((g, cfg["gyro_bias0"]), (a, cfg["accel_bias0"])):
        assert np.all(np.abs(b) <= b0)
        assert np.std(b, axis=0) == pytest.approx(np.full(3, b0 / math.sqrt(3.0)), rel=0.05)
        assert np.abs(b).max() > 0.99 * b0


@pytest.mark.parametrize("step_us", [10_000, 100_000])
def test_bias_random_walk_grows_as_sigma_sqrt_t(sim, step_us):
    # White noise and turn-on bias off, vehicle at rest: the readings are the bias itself.
    cfg = dict(sim["sensors"], gyro_noise=0.0, accel_noise=0.0, gyro_bias0=0.0, accel_bias0=0.0)
    duration_s = 300.0 if step_us == 10_000 else 3000.0
    n = round(duration_s * 1e6 / step_us) + 1
    out = collect(make_sensors(cfg, sim["home"], 8), n, step_us=step_us)
    gyro = np.array([o[0].gyro_B for o in out]) / cfg["gyro_bias_rw"]
    accel = np.array([o[0].accel_B - REST_F for o in out]) / cfg["accel_bias_rw"]
    assert np.all(gyro[0] == 0.0) and np.all(accel[0] == 0.0)
    walk = np.hstack([gyro, accel])                     # unit-σ walks, 6 independent axes
    dt = step_us / 1e6
    for window_s in (1.0, 10.0):
        lag = round(window_s / dt)
        inc = walk[lag::lag] - walk[:-lag:lag]          # non-overlapping increments
        # std of the increments = sqrt(window): within 4 standard errors of the estimate
        tol = 4.0 / math.sqrt(2.0 * inc.size)
        assert np.std(inc) / math.sqrt(window_s) == pytest.approx(1.0, abs=tol)


# --- latency and rates -------------------------------------------------------------------

@pytest.mark.parametrize("latency_s", [0.010, 0.030])
def test_fix_time_stamp_lags_by_the_latency_and_equals_the_earlier_truth(sim, latency_s):
    cfg = dict(sim["sensors"], fix_noise=0.0, fix_latency=latency_s)
    fixes = [(k * STEP_US, o[3]) for k, o in enumerate(collect(make_sensors(cfg, sim["home"], 1), 300,
                                                                moving_truth)) if o[3] is not None]
    lat_us = round(latency_s * 1e6)
    assert fixes[0][0] == lat_us                        # the first measurement (t = 0) arrives late
    assert len(fixes) == (300 * STEP_US - lat_us - 1) // 20_000 + 1
    for t, fix in fixes:
        assert fix.time_us == t - lat_us
        assert np.array_equal(fix.pos_W, moving_truth(fix.time_us).pos_W)


def test_rates_mag_every_step_baro_and_fix_every_second_step(sim):
    cfg = dict(sim["sensors"], gps_enabled=True)
    rates = (cfg["mag_rate_hz"], cfg["baro_rate_hz"], cfg["fix_rate_hz"], cfg["gps_rate_hz"])
    assert rates == (100, 50, 50, 10)
    out = collect(make_sensors(cfg, sim["home"], 2), 1000)
    steps = lambda i: [k for k, o in enumerate(out) if o[i] is not None]
    assert steps(1) == list(range(1000))
    assert steps(2) == list(range(0, 1000, 2))
    assert steps(3) == list(range(1, 1000, 2))          # measured on even steps, 10 ms late
    assert steps(4) == list(range(0, 1000, 10))
    assert all(o[0].time_us == k * STEP_US for k, o in enumerate(out))


def test_rate_that_does_not_divide_the_link_rate_emits_on_reaching_the_sample_time(sim):
    cfg = dict(sim["sensors"], baro_rate_hz=30, mag_rate_hz=7)
    out = collect(make_sensors(cfg, sim["home"], 2), 3001)             # 30 s
    baro = [k * STEP_US for k, o in enumerate(out) if o[2] is not None]
    mag = [k * STEP_US for k, o in enumerate(out) if o[1] is not None]
    assert len(baro) == 30 * 30 + 1 and len(mag) == 7 * 30 + 1         # no drift
    for n, t in enumerate(baro):                       # the first step at or after n/30 s
        assert round(n * 1e6 / 30) <= t < round(n * 1e6 / 30) + STEP_US


# --- determinism, config -----------------------------------------------------------------

def _stream(sim, seed, **over):
    out = collect(make_sensors(dict(sim["sensors"], **over), sim["home"], seed), 200, moving_truth)
    return np.concatenate([np.concatenate([o[0].gyro_B, o[0].accel_B, o[1].field_B]) for o in out]
                          + [o[3].pos_W for o in out if o[3] is not None]
                          + [[o[2].alt_m, o[2].pressure_hpa] for o in out if o[2] is not None])


def test_same_seed_gives_bit_identical_samples_and_different_seeds_differ(sim):
    assert np.array_equal(_stream(sim, 3), _stream(sim, 3))
    ss = np.random.SeedSequence(3)
    assert np.array_equal(_stream(sim, ss), _stream(sim, ss))
    assert np.array_equal(_stream(sim, ss), _stream(sim, 3))
    assert not np.array_equal(_stream(sim, 3), _stream(sim, 4))


def test_enabling_gps_does_not_change_the_other_sensors_noise(sim):
    assert np.array_equal(_stream(sim, 3, gps_enabled=False), _stream(sim, 3, gps_enabled=True))


def test_bad_sensor_settings_raise_config_errors(sim):
    with pytest.raises(ConfigError):
        make_sensors(dict(sim["sensors"], bogus=1), sim["home"], 0)
    with pytest.raises(ConfigError):
        make_sensors({k: v for k, v in sim["sensors"].items() if k != "gyro_noise"}, sim["home"], 0)
    with pytest.raises(ConfigError):
        make_sensors(dict(sim["sensors"], baro_rate_hz=0), sim["home"], 0)
    with pytest.raises(ConfigError):
        make_sensors(sim["sensors"], {"lat_deg": 0.0}, 0)


def test_a_plant_reset_to_an_earlier_time_restarts_the_schedules_without_failing(sim):
    suite = make_sensors(sim["sensors"], sim["home"], 6)
    collect(suite, 101)                                  # 0 .. 1 s
    bias = suite.gyro_bias.copy()
    out = [suite.measure(0, truth_at(0), REST_F)]       # back to 0 s: no walk over a negative dt
    assert np.array_equal(suite.gyro_bias, bias)
    out += [suite.measure(k * STEP_US, truth_at(k * STEP_US), REST_F) for k in (1, 2, 3)]
    assert [o[2] is not None for o in out] == [True, False, True, False]      # baro from the new start
    assert [o[3] is not None for o in out] == [False, True, False, True]      # fixes in flight dropped
    assert not np.array_equal(suite.gyro_bias, bias)     # then the walk goes on
