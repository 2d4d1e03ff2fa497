"""Per-sensor consistency of an aiding sensor: its noise scale and its failure (design.md §5.3).

PX4's EKF2 keeps a test ratio per sensor and acts on it with persistence. Here each aiding
sensor that is not the primary position source (the magnetometer, the barometer) has a
:class:`SensorConsistency`: the running mean ``ratio`` of its NIS per degree of freedom over
``window`` samples (every sample, accepted or not, each capped at ``cap``), computed against
the innovation covariance with the sensor's present noise scale ``s`` (R = s R₀). While
``ratio`` stays within ``ratio_hi`` and ``s`` = 1 nothing changes (the nominal flight is the
same, bit for bit). Once ``ratio`` passes ``ratio_hi`` the sensor is noisier than its model and
the scale follows it::

    s ← max(1, s · ratio^(1/window))          (a fixed point at ratio = 1: S matches the data)

so a sensor ten times noisier than its model is fused at a hundredth of the weight of a good
one, not rejected, and its rejections are its own, not the estimator's. When ``s`` passes
``fail_scale`` (its noise ``√fail_scale`` times the model: nonsense, not noise) or no sample has
come for ``timeout_s``, the sensor is declared failed: it is not fused again, and the time and
the cause are kept (``failed_us``, ``cause``: ``garbage`` or ``off``). A sample that repeats
bit for bit ``n_stuck`` times in a row (:meth:`SensorConsistency.observe_value`) fails it as
``stuck``.

Pure and tiny: a few floats per sample, no arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SensorConsistency"]


@dataclass
class SensorConsistency:
    """Noise scale and failure state of one aiding sensor (module docstring).

    Parameters
    ----------
    dof : degrees of freedom of one sample.
    window : samples of the running ratio and of the scale's time constant.
    ratio_hi : the ratio past which the scale starts to follow the data [-].
    fail_scale : the noise scale (variance ratio) past which the sensor is failed [-].
    timeout_s : without a sample this long the sensor is failed (off) [s]; ≤ 0: never.
    cap : the largest NIS per DOF one sample may add (one wild sample moves little) [-].
    """

    dof: int
    window: int = 100
    ratio_hi: float = 3.0
    fail_scale: float = 2500.0
    timeout_s: float = 0.5
    cap: float = 1.0e4
    ratio: float = 1.0
    scale: float = 1.0
    failed: bool = False
    failed_us: int | None = None
    cause: str = ""
    last_us: int | None = None
    peak_scale: float = 1.0
    n_stuck: int = 20
    _last_value: tuple | None = None
    _same: int = 0

    def observe_value(self, value: tuple, t_us: int) -> None:
        """The sample itself (a tuple of floats): ``n_stuck`` fresh samples in a row equal bit for
        bit fail the sensor as ``stuck`` (a real sensor's noise never repeats a sample)."""
        if self.failed:
            return
        if value == self._last_value:
            self._same += 1
            if self._same >= self.n_stuck:
                self._fail(t_us, "stuck")
        else:
            self._same = 0
            self._last_value = value

    def observe(self, nis: float, t_us: int) -> None:
        """One sample's NIS (computed with R = scale R₀) at ``t_us``."""
        self.last_us = t_us
        if self.failed:
            return
        e = nis / self.dof if math.isfinite(nis) else self.cap
        e = self.cap if e > self.cap else e
        self.ratio += (e - self.ratio) / self.window
        if self.scale > 1.0 or self.ratio > self.ratio_hi:
            s = self.scale * self.ratio ** (1.0 / self.window)
            self.scale = 1.0 if s < 1.0 else s
            if self.scale > self.peak_scale:
                self.peak_scale = self.scale
            if self.scale > self.fail_scale:
                self._fail(t_us, "garbage")

    def check_timeout(self, now_us: int, since_us: int) -> None:
        """Fail the sensor (off) if nothing came for ``timeout_s`` (``since_us``: the start, if
        nothing ever came)."""
        if self.failed or self.timeout_s <= 0.0:
            return
        last = self.last_us if self.last_us is not None else since_us
        if (now_us - last) * 1e-6 > self.timeout_s:
            self._fail(now_us, "off")

    def _fail(self, t_us: int, cause: str) -> None:
        self.failed = True
        self.failed_us = int(t_us)
        self.cause = cause
