"""IMU plausibility (design.md §5.3): a stuck or garbage gyro / accelerometer is found with
persistence, a healthy noisy one never."""

import numpy as np
import pytest

from autopilot.estimation.imu_check import ImuPlausibility


def _healthy(n, rng, flying=True, chk=None):
    chk = chk or ImuPlausibility()
    for k in range(n):
        g = 0.5 * np.sin(0.01 * k) + rng.normal(0, 0.003, 3)
        a = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.03, 3)
        chk.update(k * 10_000, g, a, flying)
    return chk


def test_a_healthy_noisy_imu_is_never_flagged():
    assert _healthy(20_000, np.random.default_rng(1)).failed == {}


def test_a_constant_sample_on_the_ground_is_not_stuck_but_in_flight_it_is():
    chk = ImuPlausibility(n_stuck=20)
    for k in range(100):
        chk.update(k * 10_000, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), flying=False)
    assert chk.failed == {}
    for k in range(100, 121):
        chk.update(k * 10_000, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), flying=True)
    assert chk.failed == {"gyro": ("stuck", 1_190_000), "accel": ("stuck", 1_190_000)}


@pytest.mark.parametrize("part, half", [("gyro", 10.0), ("accel", 50.0)])
def test_garbage_is_found_within_a_few_samples_and_stays_failed(part, half):
    rng = np.random.default_rng(2)
    chk = _healthy(500, rng)
    for k in range(500, 520):
        g = rng.uniform(-half, half, 3) if part == "gyro" else rng.normal(0, 0.003, 3)
        a = (rng.uniform(-half, half, 3) if part == "accel"
             else np.array([0, 0, 9.81]) + rng.normal(0, 0.03, 3))
        chk.update(k * 10_000, g, a, True)
    assert list(chk.failed) == [part] and chk.failed[part][0] == "garbage"
    assert chk.failed[part][1] <= 510 * 10_000


def test_one_wild_sample_is_no_failure_and_bad_settings_are_refused():
    chk = _healthy(100, np.random.default_rng(3))
    chk.update(1_000_000, (8.0, 0.0, 0.0), (0.0, 0.0, 9.81), True)
    chk.update(1_010_000, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), True)
    _healthy(200, np.random.default_rng(4), chk=chk)
    assert chk.failed == {}
    with pytest.raises(ValueError):
        ImuPlausibility(n_stuck=1)


def test_the_same_frame_fed_again_is_ignored():
    chk = ImuPlausibility(n_stuck=3)
    for _ in range(10):
        chk.update(1_000, (0.1, 0.0, 0.0), (0.0, 0.0, 9.81), True)
    assert chk.failed == {}


def test_an_aiding_sensor_repeating_its_sample_bit_for_bit_is_failed_as_stuck():
    from autopilot.estimation.isolation import SensorConsistency
    iso = SensorConsistency(3, n_stuck=5)
    rng = np.random.default_rng(5)
    for k in range(200):
        iso.observe_value(tuple(rng.normal(0, 0.003, 3).tolist()), k)
    assert not iso.failed
    for k in range(200, 206):
        iso.observe_value((0.2, 0.0, -0.4), k)
    assert iso.failed and iso.cause == "stuck" and iso.failed_us == 205


def test_a_slow_gyro_one_sample_in_five_is_failed_as_slow_one_lost_in_ten_is_not():
    rng = np.random.default_rng(3)
    nan3 = np.full(3, np.nan)
    chk, ok = ImuPlausibility(), ImuPlausibility()
    for k in range(2000):
        g = 0.5 * np.sin(0.01 * k) + rng.normal(0, 0.003, 3)
        a = np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.03, 3)
        chk.update(k * 10_000, g if k % 5 == 0 else nan3, a, True)
        ok.update(k * 10_000, g if k % 10 else nan3, a, True)
    assert chk.failed == {"gyro": ("slow", chk.failed["gyro"][1])}
    assert chk.failed["gyro"][1] <= 13 * 10_000         # within 13 samples
    assert ok.failed == {}
    grounded = ImuPlausibility()
    for k in range(100):
        grounded.update(k * 10_000, nan3, (0.0, 0.0, 9.81), False)
    assert grounded.failed == {}
