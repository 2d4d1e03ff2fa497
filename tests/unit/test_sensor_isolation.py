"""Per-sensor consistency (autopilot.estimation.isolation, design.md §5.3): a sensor noisier than
its model is down-weighted to its noise, nonsense or silence fails it, a good one is untouched."""

import numpy as np

from autopilot.estimation.isolation import SensorConsistency


def _feed(c, sigma_ratio, n, seed=0, dof=3, rate_hz=100):
    """NIS of samples whose noise is ``sigma_ratio`` times the model, computed with R = scale R0
    (the prior's share of S neglected, as for a sensor far noisier than the estimate)."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        y = rng.normal(scale=sigma_ratio, size=dof)
        c.observe(float(y @ y) / c.scale, k * 1_000_000 // rate_hz)


def test_a_sensor_that_matches_its_model_is_never_rescaled():
    c = SensorConsistency(3)
    _feed(c, 1.0, 100_000)
    assert c.scale == 1.0 and c.peak_scale == 1.0 and not c.failed


def test_ten_times_the_noise_is_fused_at_a_hundredth_of_the_weight():
    c = SensorConsistency(3)
    _feed(c, 10.0, 3000)
    assert 60.0 < c.scale < 160.0 and not c.failed


def test_nonsense_fails_the_sensor_as_garbage_within_two_seconds():
    c = SensorConsistency(3)
    _feed(c, 300.0, 200)
    assert c.failed and c.cause == "garbage" and c.failed_us <= 2_000_000


def test_silence_fails_the_sensor_as_off_after_its_timeout():
    c = SensorConsistency(3, timeout_s=0.5)
    _feed(c, 1.0, 10)
    c.check_timeout(500_000, 0)
    assert not c.failed
    c.check_timeout(600_001, 0)
    assert c.failed and c.cause == "off" and c.failed_us == 600_001


def test_a_failed_sensor_stays_failed_and_its_samples_change_nothing():
    c = SensorConsistency(1)
    _feed(c, 1e4, 300, dof=1)
    s = c.scale
    _feed(c, 1.0, 100, dof=1)
    assert c.failed and c.scale == s
