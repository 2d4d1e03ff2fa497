"""Per-sensor consistency of an aiding sensor: its noise scale and its failure (design.md §5.3).

PX4's EKF2 keeps a test ratio per sensor and acts on it with persistence. Here each aiding
sensor that is not the primary position source (the magnetometer, the barometer) has a
:class:`SensorConsistency`: the running mean ``ratio`` of its NIS per degree of freedom over
``window`` samples (every sample, accepted or not, each capped at ``cap``), computed against
the innovation covariance with the sensor's present noise scale ``s`` (R = s R₀). While
``ratio`` stays within ``ratio_hi`` and ``s`` = 1 nothing changes (the nominal flight is the
same, bit for bit). Once ``ratio`` passes ``ratio_hi`` the sensor is noisier than its model and
its noise is measured directly: each sample's implied scale ``e = s · NIS / dof`` (its innovation
power over R₀'s, the prior's share of S neglected: a few per cent at the model's noise, nothing
at ten times it; each capped at ``cap``) is averaged, from the sample that tripped the test, by
a running mean ``level`` (weight 1/n, then 1/``window``), and ``s = max(1, level)``::

    level ← level + (e − level) · max(1/n, 1/window),     s = max(1, level)

an unbiased estimate of the true noise ratio with no integrator in it (a fixed point at ratio =
1, as S matching the data asks, reached in one window without overshoot). For the first
``settle`` samples after the test trips the sensor is *settling* (:attr:`holding`): observed,
not fused, so samples whose weight is not yet known never pull the state (fused at a scale still
rising from 1, a magnetometer ten times noisier than its model was fused at up to a hundred times
its weight and tilted the estimate for tens of seconds). A sensor ten times noisier than its
model is then fused at a hundredth of the weight of a good one, not rejected, and its rejections
are its own, not the estimator's. When ``s`` passes ``fail_scale`` (its noise ``√fail_scale``
times the model: nonsense, not noise) once settled, or no sample has come for ``timeout_s``, the
sensor is declared failed: it is not fused again, and the time and the cause are kept
(``failed_us``, ``cause``: ``garbage`` or ``off``). A sample that repeats bit for bit
``n_stuck`` times in a row (:meth:`SensorConsistency.observe_value`) fails it as ``stuck``.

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
    cap : the largest NIS per DOF (before the test trips) or implied scale (after) one sample may
        add (one wild sample moves little) [-].
    settle : samples after the test trips that are observed and not fused (:attr:`holding`).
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
    settle: int = 25
    level: float = 1.0
    adapting: bool = False
    _n: int = 0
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

    @property
    def holding(self) -> bool:
        """Settling: the ``settle`` samples after the one that tripped the test are observed, not
        fused."""
        return self.adapting and self._n <= self.settle

    def observe(self, nis: float, t_us: int) -> None:
        """One sample's NIS (computed with R = scale R₀) at ``t_us``."""
        self.last_us = t_us
        if self.failed:
            return
        e = nis / self.dof if math.isfinite(nis) else self.cap
        e = self.cap if e > self.cap else e
        self.ratio += (e - self.ratio) / self.window
        if not self.adapting:
            if not self.ratio > self.ratio_hi:
                return
            self.adapting = True              # noisier than its model: measure it (settling)
            self._n = 0
            self.level = 0.0
        implied = self.scale * nis / self.dof if math.isfinite(nis) else self.cap
        implied = self.cap if implied > self.cap else implied
        self._n += 1
        self.level += (implied - self.level) * max(1.0 / self._n, 1.0 / self.window)
        self.scale = 1.0 if self.level < 1.0 else self.level
        if self.scale > self.peak_scale and not self.holding:
            self.peak_scale = self.scale      # the largest scale fused at
        if self.scale > self.fail_scale and self._n > self.settle:
            self._fail(t_us, "garbage")

    def restart(self) -> None:
        """The state has just been reset to this sensor (design.md §5.3): the innovations seen so
        far measured the state's error, not the sensor's noise. Back to the model (scale 1, not
        adapting); a failed sensor stays failed."""
        if self.failed:
            return
        self.ratio = self.scale = self.level = 1.0
        self.adapting = False
        self._n = 0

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
