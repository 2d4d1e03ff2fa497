"""Second-order Butterworth low-pass filter, streaming, vectorised over channels (design.md §4.2).

One filter class serves every INDI loop: the gyro, the accelerometer and the actuator-model
moments and forces all pass through *the same* filter, so that the measured angular
acceleration and the modelled moment carry the same delay (Smeur, Chu & de Croon 2016;
Paparazzi ``low_pass_filter.h``).

Continuous prototype (cut-off ω_c = 2π f_c)::

    H(s) = ω_c² / (s² + √2 ω_c s + ω_c²)

discretised by the bilinear (Tustin) transform with frequency pre-warping at the loop rate,
as :func:`scipy.signal.butter` does for a digital design with ``fs = 1/dt``::

    H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)

realised in transposed direct form II (two state words per channel)::

    y = b0 x + s1;   s1 ← b1 x − a1 y + s2;   s2 ← b2 x − a2 y

computed as one 3×3 matrix product on the stacked (x, s1, s2) of all channels::

    [y, s1, s2]ᵀ ← [[b0, 1, 0], [b1 − a1 b0, −a1, 1], [b2 − a2 b0, −a2, 0]] [x, s1, s2]ᵀ

The derivative is the backward difference of the filter's last two outputs,
ẏ_k = (y_k − y_{k−1}) / dt (Paparazzi ``stabilization_indi``); :meth:`midpoint` gives the
mean of the same two outputs, which sits at the same instant (t_k − dt/2) as that derivative.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

__all__ = ["LowPass2"]


class LowPass2:
    """Second-order Butterworth low-pass filter on ``n`` channels.

    Parameters
    ----------
    cutoff_hz : float
        Cut-off frequency f_c [Hz], 0 < f_c < 1/(2 dt).
    dt_s : float
        Sample period [s].
    n : int
        Number of independent channels filtered in parallel.
    """

    def __init__(self, cutoff_hz: float, dt_s: float, n: int):
        if dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        nyquist = 0.5 / dt_s
        if not 0 < cutoff_hz < nyquist:
            raise ValueError(f"cutoff_hz must be in (0, {nyquist:g}) Hz, got {cutoff_hz}")
        b, a = signal.butter(2, cutoff_hz, btype="low", fs=1.0 / dt_s)
        self.b = np.asarray(b, dtype=float)
        self.a = np.asarray(a, dtype=float)  # a[0] == 1
        self.dt_s = float(dt_s)
        self.cutoff_hz = float(cutoff_hz)
        self.n = int(n)
        self._b0, self._b1, self._b2 = (float(v) for v in self.b)
        self._a1, self._a2 = float(self.a[1]), float(self.a[2])
        self._inv_dt = 1.0 / self.dt_s
        b0, b1, b2, a1, a2 = self._b0, self._b1, self._b2, self._a1, self._a2
        self._C = np.array([[b0, 1.0, 0.0], [b1 - a1 * b0, -a1, 1.0], [b2 - a2 * b0, -a2, 0.0]])
        self._Z = np.zeros((3, self.n))  # rows: x, s1, s2
        self.reset(np.zeros(self.n))

    def reset(self, x0) -> None:
        """Set the filter to the steady state of a constant input ``x0`` (shape (n,)).

        At DC the gain is one (Σb = Σa), so y = x0 and
        s1 = (1 − b0) x0, s2 = (b2 − a2) x0.
        """
        x0 = np.array(x0, dtype=float).reshape(self.n)
        self._Z[0] = x0
        self._Z[1] = (1.0 - self._b0) * x0
        self._Z[2] = (self._b2 - self._a2) * x0
        self._y = x0.copy()
        self._y_prev = x0.copy()

    def update(self, x) -> np.ndarray:
        """Filter one sample ``x`` (shape (n,)); returns the new output y_k (shape (n,))."""
        Z = self._Z
        Z[0] = x
        out = self._C.dot(Z)  # (ndarray.dot: the same result as @, half its call cost)
        Z[1:] = out[1:]
        self._y_prev = self._y
        self._y = y = out[0]
        return y

    def update_lists(self, x) -> tuple[list, list]:
        """:meth:`update`, returning (y_k, y_{k−1}) as lists of floats (the controller's hot path:
        derivative and midpoint are then a few scalar operations, the same IEEE operations as
        :meth:`derivative` and :meth:`midpoint`)."""
        prev = self._y.tolist()
        return self.update(x).tolist(), prev

    @property
    def output(self) -> np.ndarray:
        """The latest output y_k (shape (n,))."""
        return self._y

    def derivative(self) -> np.ndarray:
        """(y_k − y_{k−1}) / dt (shape (n,)), the rate of the output at t_k − dt/2."""
        return (self._y - self._y_prev) * self._inv_dt

    def midpoint(self) -> np.ndarray:
        """(y_k + y_{k−1}) / 2 (shape (n,)), the output at the instant of :meth:`derivative`."""
        return 0.5 * (self._y + self._y_prev)

    def group_delay_dc_s(self) -> float:
        """Low-frequency group delay of the continuous prototype, √2/ω_c [s]."""
        return float(np.sqrt(2.0) / (2.0 * np.pi * self.cutoff_hz))
