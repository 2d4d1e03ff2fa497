"""The INDI low-pass filter (design.md §4.2): one second-order Butterworth, streaming, n channels."""

import numpy as np
import pytest
from scipy import signal

from autopilot.control.filters import LowPass2


def test_coefficients_are_scipy_butterworth_at_the_loop_rate():
    f = LowPass2(10.0, 0.01, 3)
    b, a = signal.butter(2, 10.0, fs=100.0)
    assert np.allclose(f.b, b) and np.allclose(f.a, a)


def test_streaming_output_equals_lfilter_on_every_channel():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 4))
    f = LowPass2(7.0, 0.01, 4)
    y = np.array([f.update(xi).copy() for xi in x])
    ref = signal.lfilter(f.b, f.a, x, axis=0)
    assert np.allclose(y, ref, atol=1e-12)


def test_reset_to_a_constant_is_a_steady_state():
    f = LowPass2(10.0, 0.01, 2)
    x0 = np.array([3.0, -1.5])
    f.reset(x0)
    for _ in range(50):
        y = f.update(x0)
    assert np.allclose(y, x0, atol=1e-12)
    assert np.allclose(f.derivative(), 0.0, atol=1e-9)


def test_derivative_of_a_ramp_converges_to_its_slope():
    dt, slope = 0.01, 2.5
    f = LowPass2(10.0, dt, 1)
    for k in range(300):
        f.update(np.array([slope * k * dt]))
    assert f.derivative()[0] == pytest.approx(slope, rel=1e-6)
    assert f.midpoint()[0] == pytest.approx(0.5 * (f.output[0] + f.output[0] - slope * dt), rel=1e-6)


def test_dc_gain_is_one_and_cutoff_gain_is_minus_3_db():
    f = LowPass2(10.0, 0.01, 1)
    w, h = signal.freqz(f.b, f.a, worN=[0.0, 10.0], fs=100.0)
    assert abs(h[0]) == pytest.approx(1.0)
    assert abs(h[1]) == pytest.approx(1 / np.sqrt(2), rel=1e-6)


def test_cutoff_above_nyquist_is_refused():
    with pytest.raises(ValueError):
        LowPass2(60.0, 0.01, 1)
