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


def test_the_noise_scale_settles_to_the_true_noise_within_a_window_without_overshoot():
    # the old multiplicative law (an integrator behind a running mean) peaked at 15x the true
    # variance ratio and took seconds to come back; the direct estimate does neither
    c = SensorConsistency(3)
    _feed(c, 10.0, 100)
    assert 75.0 < c.scale < 125.0
    _feed(c, 10.0, 3000, seed=1)
    assert 75.0 < c.scale < 125.0 and c.peak_scale < 150.0 and not c.failed


def test_a_noisier_sensor_is_held_unfused_while_its_scale_settles():
    c = SensorConsistency(3, settle=25)
    rng = np.random.default_rng(3)
    held = []
    for k in range(200):
        y = rng.normal(scale=10.0, size=3)
        held.append(c.holding)                # what the filter sees before fusing sample k
        c.observe(float(y @ y) / c.scale, k * 10_000)
    first = held.index(True)
    assert first <= 5                         # the ratio test trips within a few samples
    assert all(held[first:first + 25]) and not any(held[first + 25:])   # the 25 after the trip


def test_a_sensor_at_its_model_never_holds_and_its_level_is_not_used():
    c = SensorConsistency(3)
    rng = np.random.default_rng(4)
    for k in range(20_000):
        assert not c.holding
        y = rng.normal(size=3)
        c.observe(float(y @ y), k * 10_000)
    assert c.scale == 1.0 and not c.adapting


def test_garbage_is_failed_once_settled_and_not_before():
    c = SensorConsistency(3, settle=25)
    _feed(c, 300.0, 24)
    assert not c.failed                       # fewer than settle samples since the test tripped
    _feed(c, 300.0, 10, seed=5)
    assert c.failed and c.cause == "garbage"


def test_one_wild_sample_neither_fails_nor_lastingly_rescales_a_good_sensor():
    c = SensorConsistency(3)
    _feed(c, 1.0, 500)
    c.observe(1e12, 5_000_000)
    _feed(c, 1.0, 1000, seed=6)
    assert not c.failed and c.scale < 1.5


def test_restart_returns_a_rescaled_sensor_to_its_model_but_not_a_failed_one():
    c = SensorConsistency(3)
    _feed(c, 10.0, 300)
    assert c.scale > 50.0
    c.restart()                               # the state was reset to it (design.md §5.3)
    assert (c.scale, c.ratio, c.adapting, c.holding) == (1.0, 1.0, False, False)
    _feed(c, 1.0, 1000, seed=7)
    assert c.scale == 1.0
    g = SensorConsistency(3)
    _feed(g, 300.0, 100)
    g.restart()
    assert g.failed and g.cause == "garbage"
