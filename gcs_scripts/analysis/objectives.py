"""The tuning objectives ITAE and ISE of the tracking error (design.md §7.2).

The paper tuned its gains with NSGA-II minimising ITAE and ISE (Taherinezhad &
Ramirez-Serrano 2023, §3 after Eq. 30). Here both integrate the five scored errors of
:mod:`gcs_scripts.analysis.scoring` (x, y, z [m], theta, psi [rad]; actual minus desired, psi
wrapped), each divided by its paper Table 4 RMSE so every axis weighs the same relative to what
the paper achieved, over the whole path t in [0, T] (path time, after the EKF alignment):

.. math::

    \\mathrm{ITAE} = \\int_0^T t \\sum_i |e_i(t)| / r_i \\, dt, \\qquad
    \\mathrm{ISE} = \\int_0^T \\sum_i (e_i(t) / r_i)^2 \\, dt

with r = Table 4 (x 0.0281, y 0.1913, z 0.0062 m, theta 0.0082, psi 0.0082 rad), discretised by
the rectangle rule on the 100 Hz samples (dt = sample spacing). Units: ITAE s², ISE s.
"""

from __future__ import annotations

import numpy as np

from gcs_scripts.analysis.scoring import AXES, PAPER_TABLE4_RMSE

__all__ = ["WEIGHTS", "itae_ise"]

#: Per-axis weights 1 / r_i of the objectives (order :data:`AXES`).
WEIGHTS = np.array([1.0 / PAPER_TABLE4_RMSE[k] for k in AXES])


def itae_ise(t_s: np.ndarray, errors: np.ndarray) -> tuple[float, float]:
    """(ITAE [s²], ISE [s]) of an (N, 5) error array sampled at path times ``t_s`` (N,), uniform.

    Non-finite errors give (inf, inf): a diverged flight is worse than any flown one.
    """
    t = np.asarray(t_s, dtype=float)
    e = np.asarray(errors, dtype=float)
    if e.ndim != 2 or e.shape[1] != len(AXES) or e.shape[0] != t.shape[0] or t.shape[0] < 2:
        raise ValueError(f"need t (N>=2,) and errors (N, {len(AXES)}), got {t.shape} and {e.shape}")
    if not np.all(np.isfinite(e)):
        return float("inf"), float("inf")
    dt = float(t[1] - t[0])
    w = np.abs(e) * WEIGHTS
    itae = float(np.sum(t * w.sum(axis=1)) * dt)
    ise = float(np.sum((w**2).sum(axis=1)) * dt)
    return itae, ise
