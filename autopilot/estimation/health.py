"""Health reporting of the Navig8 EKF (design.md §5): per-sensor innovation statistics, flags."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["EkfFlags", "InnovationHealth", "EkfHealth", "SensorStats", "COV_REASONS", "UNUSABLE_REASONS"]


class EkfFlags(NamedTuple):
    """What the autopilot acts on each step (a subset of :class:`EkfHealth`)."""

    diverged: bool
    starved: bool
    reason: str


COV_REASONS = ("", "non-finite state or covariance", "position covariance", "attitude covariance")

#: Divergence reasons after which the attitude estimate cannot be flown on (design.md §5.2: the
#: estimator failsafe then terminates instead of landing, COM_EKF_TERM).
UNUSABLE_REASONS = frozenset({"non-finite state or covariance", "attitude covariance", "numerical fault"})


@dataclass(frozen=True, slots=True)
class InnovationHealth:
    """Innovation statistics of one sensor.

    nis : latest normalised innovation squared; nis_avg : exponential running average of the
    accepted ones (window EKF_NIS_WINDOW); nis_mean : mean of all accepted; test_ratio : latest
    nis / gate (> 1 rejected); accepted, rejected, stale (older than the fusion horizon), singular
    (skipped: innovation covariance not invertible) : counts; consecutive_rejected;
    since_accept_s : time since the last accepted one [s] (inf if never).
    """

    dof: int
    nis: float
    nis_avg: float
    nis_mean: float
    test_ratio: float
    accepted: int
    rejected: int
    stale: int
    consecutive_rejected: int
    since_accept_s: float
    singular: int = 0


@dataclass(frozen=True, slots=True)
class EkfHealth:
    """Estimator health (design.md §5): the autopilot acts on ``diverged`` and ``starved``.

    cov_diag : (15,) diagonal of P at the delayed epoch; cov_trace : its sum.
    resets : position resets to the fix (EKF_FIX_RESET); imu_rejected : non-finite IMU samples
    dropped; baro_offset_m : the learnt barometer offset [m]. starved_imu / starved_fix say which
    input is missing; diverged_reason names the first failed check. horizon_s : the fusion horizon
    now [s] (grows with the measured delay, EKF_HORIZON_MAX); faults : exceptions caught inside
    the filter (each latches diverged, reason "numerical fault"; fault names the first).
    """

    time_us: int
    initialised: bool
    fix: InnovationHealth
    mag: InnovationHealth
    baro: InnovationHealth
    cov_diag: np.ndarray
    cov_trace: float
    baro_offset_m: float
    resets: int
    imu_rejected: int
    starved_imu: bool
    starved_fix: bool
    starved: bool
    diverged: bool
    diverged_reason: str
    horizon_s: float = 0.0
    faults: int = 0
    fault: str = ""


@dataclass
class SensorStats:
    """Running innovation statistics of one sensor (mutable, owned by the filter)."""

    dof: int
    gate: float
    alpha: float
    nis: float = float("nan")
    nis_avg: float = float("nan")
    nis_sum: float = 0.0
    accepted: int = 0
    rejected: int = 0
    stale: int = 0
    singular: int = 0
    consecutive: int = 0
    last_accept_us: int | None = None

    def record(self, nis: float, accepted: bool, t_us: int) -> None:
        self.nis = nis
        if accepted:
            self.accepted += 1
            self.consecutive = 0
            self.nis_sum += nis
            self.nis_avg = nis if self.accepted == 1 else self.nis_avg + self.alpha * (nis - self.nis_avg)
            self.last_accept_us = t_us
        else:
            self.rejected += 1
            self.consecutive += 1

    def snapshot(self, now_us: int) -> InnovationHealth:
        since = float("inf") if self.last_accept_us is None else (now_us - self.last_accept_us) * 1e-6
        return InnovationHealth(dof=self.dof, nis=self.nis, nis_avg=self.nis_avg,
                            nis_mean=self.nis_sum / self.accepted if self.accepted else float("nan"),
                            test_ratio=self.nis / self.gate, accepted=self.accepted, rejected=self.rejected,
                            stale=self.stale, consecutive_rejected=self.consecutive, since_accept_s=since,
                            singular=self.singular)
