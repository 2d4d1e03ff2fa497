"""Stationary alignment of the Navig8 EKF (design.md §5): gyro bias from the mean, attitude by
TRIAD from gravity (primary) and the magnetic field (secondary), and the initial covariance that
goes with it.

At rest the accelerometer reads ``f̄ = R_WBᵀ (0, 0, g) + b_a``. Its magnitude gives the vertical
accelerometer bias (``|f̄| - g``); its direction gives the tilt, but only up to the horizontal
accelerometer bias, which is indistinguishable from tilt: with the body-side attitude error
``δθ`` (``R_true = R̂ (I + [δθ]×)``) the constraint is ``[u]× δθ = -b_a⊥`` (``u = R̂ᵀ e_z g``),
so ``δθ_tilt = [u]× b_a / |u|²``. :func:`aligned_covariance` writes that correlation into P0.
Pure functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.model.frames import R_to_quat, skew

__all__ = ["Alignment", "triad", "align_stationary", "aligned_covariance"]


@dataclass(frozen=True, slots=True)
class Alignment:
    """Result of a stationary alignment.

    q_WB : (4,) attitude; gyro_bias : (3,) [rad/s]; accel_bias : (3,) [m/s²] (vertical part
    only); u_B : (3,) mean specific force [m/s²]; n_imu, n_mag : samples used.
    """

    q_WB: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    u_B: np.ndarray
    n_imu: int
    n_mag: int


def _unit(v) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise ValueError("TRIAD: zero-length vector")
    return np.asarray(v, dtype=float) / n


def triad(b1, b2, r1, r2) -> np.ndarray:
    """R_WB from two body vectors and their world counterparts (b1 ↔ r1 exact, b2 ↔ r2 in the
    plane they span). Shuster & Oh 1981."""
    tb1, tr1 = _unit(b1), _unit(r1)
    tb2, tr2 = _unit(np.cross(b1, b2)), _unit(np.cross(r1, r2))
    Tb = np.column_stack([tb1, tb2, np.cross(tb1, tb2)])
    Tr = np.column_stack([tr1, tr2, np.cross(tr1, tr2)])
    return Tr @ Tb.T


def align_stationary(gyro_B, accel_B, mag_B, mag_field_W, gravity: float) -> Alignment:
    """Align from stationary samples.

    Parameters
    ----------
    gyro_B, accel_B : (N, 3) arrays of IMU samples [rad/s], [m/s²] (body).
    mag_B : (M, 3) magnetometer samples [gauss] (body).
    mag_field_W : (3,) earth field in W [gauss].
    gravity : g [m/s²].
    """
    gyro_B, accel_B, mag_B = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (gyro_B, accel_B, mag_B))
    if len(gyro_B) == 0 or len(mag_B) == 0:
        raise ValueError("alignment needs IMU and magnetometer samples")
    u = accel_B.mean(axis=0)
    m = mag_B.mean(axis=0)
    R = triad(u, m, np.array([0.0, 0.0, 1.0]), np.asarray(mag_field_W, dtype=float))
    ba = _unit(u) * (float(np.linalg.norm(u)) - gravity)
    return Alignment(q_WB=R_to_quat(R), gyro_bias=gyro_B.mean(axis=0), accel_bias=ba,
                     u_B=u, n_imu=len(gyro_B), n_mag=len(mag_B))


def aligned_covariance(al: Alignment, sig_pos: float, sig_vel: float, sig_yaw: float,
                       sig_accel_bias: float, gyro_noise: float, accel_noise: float) -> np.ndarray:
    """P0 (15x15) after :func:`align_stationary`.

    sig_pos, sig_vel [m], [m/s]; sig_yaw [rad] heading uncertainty (about the vertical);
    sig_accel_bias [m/s²] prior on the horizontal accelerometer bias; gyro_noise, accel_noise
    per-sample white noise (the means of ``n_imu`` samples set the gyro-bias and vertical
    accelerometer-bias variances).
    """
    P = np.zeros((15, 15))
    P[0:3, 0:3] = np.eye(3) * sig_pos ** 2
    P[3:6, 3:6] = np.eye(3) * sig_vel ** 2
    uh = _unit(al.u_B)
    par = np.outer(uh, uh)
    var_par = accel_noise ** 2 / al.n_imu
    Sba = sig_accel_bias ** 2 * (np.eye(3) - par) + var_par * par
    J = skew(al.u_B) / float(al.u_B @ al.u_B)       # δθ_tilt = J b_a
    var_tilt_noise = (accel_noise ** 2 / al.n_imu) / float(al.u_B @ al.u_B)
    Pth = J @ Sba @ J.T + sig_yaw ** 2 * par + np.eye(3) * var_tilt_noise
    P[6:9, 6:9] = Pth
    P[6:9, 12:15] = J @ Sba
    P[12:15, 6:9] = (J @ Sba).T
    P[12:15, 12:15] = Sba
    P[9:12, 9:12] = np.eye(3) * gyro_noise ** 2 / al.n_imu
    return P
