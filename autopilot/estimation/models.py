"""Process and measurement models of the Navig8 error-state EKF (design.md §2, §5).

Pure functions, no state. Two versions of each piece live here:

* numba kernels (``@njit(cache=True)``, in place) -- the fast path the filter runs every step;
* plain numpy builders of F, Q, H and h -- the reference the kernels are tested against, and
  what the filterpy backend (:class:`filterpy.kalman.ExtendedKalmanFilter`) consumes.

Frames (design.md §2): world W z-up, body B forward-left-up, gravity ``g_W = (0, 0, -g)``. The
accelerometer measures the specific force ``f_B = R_WBᵀ (a_W - g_W)``.

Nominal state ``xn`` (16): ``p_W (0:3), v_W (3:6), q_WB (6:10, w x y z), b_g (10:13), b_a (13:16)``.
Error state ``δx`` (15): ``δp (0:3), δv (3:6), δθ (6:9), δb_g (9:12), δb_a (12:15)`` with the
attitude error local (body side): ``q_true = q ⊗ Exp(δθ)``, ``R_true = R (I + [δθ]×)``.

Continuous error dynamics (Solà 2017, "Quaternion kinematics for the error-state KF", §5.3.3,
local error), with ``ω = ω_m - b_g`` and ``a = f_m - b_a``::

    δṗ = δv
    δv̇ = -R [a]× δθ - R δb_a - R n_a
    δθ̇ = -[ω]× δθ - δb_g - n_g
    δḃ_g = w_g,   δḃ_a = w_a

discretised to first order, ``F = I + A dt``; the process noise is diagonal with the IMU noise
given *per sample* (the sim's convention, design.md §3.6): ``Q_v = σ_a² dt²``, ``Q_θ = σ_g² dt²``,
and the bias random walks as densities: ``Q_bg = σ_bgw² dt``, ``Q_ba = σ_baw² dt``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from autopilot.model.frames import quat_to_R

__all__ = [
    "N_ERR", "N_NOM", "I_P", "I_V", "I_Q", "I_BG", "I_BA", "E_P", "E_V", "E_TH", "E_BG", "E_BA",
    "propagate_nominal", "predict_kernel", "nav_kernel", "cov_check", "all_finite",
    "fuse_fix", "fuse_mag", "fuse_baro", "inject_reset",
    "F_matrix", "Q_diag", "H_fix", "h_fix", "H_mag", "h_mag", "H_baro", "h_baro", "reset_jacobian",
]

N_ERR = 15
N_NOM = 16
# nominal-state offsets
I_P, I_V, I_Q, I_BG, I_BA = 0, 3, 6, 10, 13
# error-state offsets
E_P, E_V, E_TH, E_BG, E_BA = 0, 3, 6, 9, 12


# --- small helpers (numba) --------------------------------------------------------------------

@njit(cache=True)
def _R_of_q(xn, R):
    """R_WB of the quaternion at xn[6:10] into R (3x3), frames.quat_to_R."""
    w, x, y, z = xn[6], xn[7], xn[8], xn[9]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _q_mul_exp(xn, rx, ry, rz):
    """xn[6:10] <- normalise(q ⊗ Exp(r)), r a rotation vector (frames.quat_from_rotvec)."""
    ang = math.sqrt(rx * rx + ry * ry + rz * rz)
    if ang < 1e-12:
        dw, s = 1.0, 0.5
    else:
        dw, s = math.cos(0.5 * ang), math.sin(0.5 * ang) / ang
    dx, dy, dz = rx * s, ry * s, rz * s
    pw, px, py, pz = xn[6], xn[7], xn[8], xn[9]
    w = pw * dw - px * dx - py * dy - pz * dz
    x = pw * dx + px * dw + py * dz - pz * dy
    y = pw * dy - px * dz + py * dw + pz * dx
    z = pw * dz + px * dy - py * dx + pz * dw
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    xn[6], xn[7], xn[8], xn[9] = w / n, x / n, y / n, z / n


# --- process model ----------------------------------------------------------------------------

@njit(cache=True)
def propagate_nominal(xn, gyro, accel, dt, g):
    """Advance the nominal state by one IMU sample, measured at the end of the step ``dt`` (in place).

    ``q ← q ⊗ Exp((ω_m - b_g) dt)`` first, then, with the rotation at the sample's time,
    ``a_W = R(q) (f_m - b_a) + g_W``, ``p += v dt + ½ a_W dt²``, ``v += a_W dt``; biases constant.
    (Rotating the specific force with the attitude of the start of the step instead would tilt
    gravity by ``ω dt``: 5 mm/s² at 0.05 rad/s, an unmodelled acceleration error.)
    """
    _q_mul_exp(xn, (gyro[0] - xn[10]) * dt, (gyro[1] - xn[11]) * dt, (gyro[2] - xn[12]) * dt)
    R = np.empty((3, 3))
    _R_of_q(xn, R)
    ax, ay, az = accel[0] - xn[13], accel[1] - xn[14], accel[2] - xn[15]
    for i in range(3):
        aw = R[i, 0] * ax + R[i, 1] * ay + R[i, 2] * az
        if i == 2:
            aw -= g
        xn[i] += xn[3 + i] * dt + 0.5 * aw * dt * dt
        xn[3 + i] += aw * dt


@njit(cache=True)
def _fill_F(xn, gyro, accel, dt, F):
    """F = I + A dt at the nominal state (before it is propagated)."""
    R = np.empty((3, 3))
    _R_of_q(xn, R)
    ax, ay, az = accel[0] - xn[13], accel[1] - xn[14], accel[2] - xn[15]
    wx, wy, wz = gyro[0] - xn[10], gyro[1] - xn[11], gyro[2] - xn[12]
    F[:, :] = 0.0
    for i in range(N_ERR):
        F[i, i] = 1.0
    for i in range(3):
        F[i, 3 + i] = dt                      # δp ← δv
        F[6 + i, 9 + i] = -dt                 # δθ ← δb_g
        # δv ← δθ: -R [a]× dt ; [a]× = [[0,-az,ay],[az,0,-ax],[-ay,ax,0]]
        F[3 + i, 6] = -(R[i, 1] * az - R[i, 2] * ay) * dt
        F[3 + i, 7] = -(-R[i, 0] * az + R[i, 2] * ax) * dt
        F[3 + i, 8] = -(R[i, 0] * ay - R[i, 1] * ax) * dt
        for j in range(3):
            F[3 + i, 12 + j] = -R[i, j] * dt  # δv ← δb_a
    # δθ ← δθ: I - [ω]× dt
    F[6, 7] = wz * dt
    F[6, 8] = -wy * dt
    F[7, 6] = -wz * dt
    F[7, 8] = wx * dt
    F[8, 6] = wy * dt
    F[8, 7] = -wx * dt


@njit(cache=True)
def predict_kernel(xn, P, gyro, accel, dt, g, q_diag, F, FP):
    """One EKF prediction in place: ``P ← F P Fᵀ + Q`` (sparse F), then the nominal state.

    ``F`` and ``FP`` are 15x15 work arrays (F holds the transition matrix on return).
    """
    _fill_F(xn, gyro, accel, dt, F)
    n = N_ERR
    for i in range(n):                        # FP = F P, skipping F's zeros
        for j in range(n):
            FP[i, j] = 0.0
        for k in range(n):
            f = F[i, k]
            if f != 0.0:
                for j in range(n):
                    FP[i, j] += f * P[k, j]
    for i in range(n):                        # P = FP Fᵀ + Q (upper triangle, mirrored)
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                f = F[j, k]
                if f != 0.0:
                    s += FP[i, k] * f
            if i == j:
                s += q_diag[i]
            P[i, j] = s
            P[j, i] = s
    propagate_nominal(xn, gyro, accel, dt, g)


@njit(cache=True)
def nav_kernel(xo, gyro, accel, g, out):
    """Outputs of the state ``xo`` with the newest IMU sample into ``out`` (9): ``ω_B = ω_m - b_g``
    (0:3), ``a_W = R (f_m - b_a) + g_W`` (3:6), ZYX Euler ``(φ, θ, ψ)`` (6:9, frames.euler_from_quat)."""
    R = np.empty((3, 3))
    _R_of_q(xo, R)
    ax, ay, az = accel[0] - xo[13], accel[1] - xo[14], accel[2] - xo[15]
    for i in range(3):
        out[i] = gyro[i] - xo[10 + i]
        out[3 + i] = R[i, 0] * ax + R[i, 1] * ay + R[i, 2] * az
    out[5] -= g
    w, x, y, z = xo[6], xo[7], xo[8], xo[9]
    out[6] = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    out[7] = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    out[8] = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


@njit(cache=True)
def all_finite(a, b):
    """True if every element of the 1-D arrays a and b is finite."""
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return False
    return True


@njit(cache=True)
def cov_check(xn, P, pos_var_max, att_var_max):
    """0 if healthy; 1 non-finite state or P; 2 a position variance > pos_var_max; 3 an attitude
    variance > att_var_max."""
    for i in range(N_NOM):
        if not math.isfinite(xn[i]):
            return 1
    for i in range(N_ERR):
        for j in range(N_ERR):
            if not math.isfinite(P[i, j]):
                return 1
    for i in range(3):
        if P[i, i] > pos_var_max:
            return 2
    for i in range(6, 9):
        if P[i, i] > att_var_max:
            return 3
    return 0


# --- update machinery -------------------------------------------------------------------------

@njit(cache=True)
def inject_reset(xn, P, dx):
    """Inject δx into the nominal state and reset the error: ``P ← G P Gᵀ`` with
    ``G = blockdiag(I, I, I - [½δθ]×, I, I)`` (Solà 2017 §6.3)."""
    for i in range(3):
        xn[i] += dx[i]
        xn[3 + i] += dx[3 + i]
        xn[10 + i] += dx[9 + i]
        xn[13 + i] += dx[12 + i]
    _q_mul_exp(xn, dx[6], dx[7], dx[8])
    hx, hy, hz = 0.5 * dx[6], 0.5 * dx[7], 0.5 * dx[8]
    G = np.array([[1.0, hz, -hy], [-hz, 1.0, hx], [hy, -hx, 1.0]])
    GP = np.empty((3, N_ERR))
    for i in range(3):                        # rows 6:9 ← G P[6:9, :]
        for j in range(N_ERR):
            GP[i, j] = G[i, 0] * P[6, j] + G[i, 1] * P[7, j] + G[i, 2] * P[8, j]
    for i in range(3):
        for j in range(N_ERR):
            P[6 + i, j] = GP[i, j]
    for i in range(N_ERR):                    # columns 6:9 ← P[:, 6:9] Gᵀ
        a, b, c = P[i, 6], P[i, 7], P[i, 8]
        for j in range(3):
            P[i, 6 + j] = a * G[j, 0] + b * G[j, 1] + c * G[j, 2]


@njit(cache=True)
def _inv_small(S, Si):
    """Inverse of a 1x1, 2x2 or 3x3 symmetric matrix (adjugate / determinant) into ``Si``.

    Returns False, leaving ``Si`` unset, when S is not invertible as an innovation covariance
    must be: a non-finite entry or a determinant that is not > 0 (design.md §5.2: the update is
    skipped and counted; a 1/det here once raised ZeroDivisionError out of a flight)."""
    m = S.shape[0]
    for a in range(m):
        for b in range(m):
            if not math.isfinite(S[a, b]):
                return False
    if m == 1:
        if not S[0, 0] > 0.0:
            return False
        Si[0, 0] = 1.0 / S[0, 0]
        return True
    if m == 3:
        a, b, c = S[0, 0], S[0, 1], S[0, 2]
        d, e, f = S[1, 0], S[1, 1], S[1, 2]
        g, h, k = S[2, 0], S[2, 1], S[2, 2]
        A, B, C = e * k - f * h, -(d * k - f * g), d * h - e * g
        det = a * A + b * B + c * C
        if not (det > 0.0 and math.isfinite(det)):
            return False
        Si[0, 0], Si[1, 0], Si[2, 0] = A / det, B / det, C / det
        Si[0, 1], Si[1, 1], Si[2, 1] = -(b * k - c * h) / det, (a * k - c * g) / det, -(a * h - b * g) / det
        Si[0, 2], Si[1, 2], Si[2, 2] = (b * f - c * e) / det, -(a * f - c * d) / det, (a * e - b * d) / det
        return True
    det = np.linalg.det(S)
    if not (det > 0.0 and math.isfinite(det)):
        return False
    Si[:, :] = np.linalg.inv(S)
    return True


@njit(cache=True)
def _times_Ht(M, H):
    """``M Hᵀ`` for an (N_ERR, N_ERR) ``M`` and an (m, N_ERR) ``H``, skipping H's zeros (each entry
    summed over k = 0..N_ERR-1 in order, from 0.0)."""
    m = H.shape[0]
    n = N_ERR
    MHt = np.zeros((n, m))
    for a in range(m):
        for k in range(n):
            h = H[a, k]
            if h != 0.0:
                for i in range(n):
                    MHt[i, a] += M[i, k] * h
    return MHt


@njit(cache=True)
def _times_small(A, B):
    """``A B`` for an (n, m) ``A`` and an (m, m) ``B`` (each entry summed over b = 0..m-1 in order,
    from 0.0)."""
    n, m = A.shape
    AB = np.zeros((n, m))
    for i in range(n):
        for a in range(m):
            s = 0.0
            for b in range(m):
                s += A[i, b] * B[b, a]
            AB[i, a] = s
    return AB


@njit(cache=True)
def _fuse(xn, P, H, y, R, gate, out):
    """Gated EKF update with the Joseph form ``P ← (I-KH) P (I-KH)ᵀ + K R Kᵀ``, evaluated through
    the structure of ``A = I - KH`` (``A P = P - K (P Hᵀ)ᵀ``, ``(A P) Aᵀ = A P - (A P Hᵀ) Kᵀ``, P
    symmetric) and skipping H's zeros; out = (nis, accepted): accepted 1.0, rejected by the gate
    0.0, skipped as numerically unusable (S singular or non-finite, :func:`_inv_small`) -1.0; an
    ``out`` of 8 also gets the innovation ``y`` in out[2:2+m] and the diagonal of S in out[5:5+m]
    (the IMU bias-step test reads them, design.md §5.3)."""
    m = H.shape[0]
    n = N_ERR
    PHt = _times_Ht(P, H)
    S = R.copy()
    for a in range(m):
        for k in range(n):
            h = H[a, k]
            if h != 0.0:
                for b in range(m):
                    S[a, b] += h * PHt[k, b]
    if out.shape[0] >= 2 + 2 * 3:             # the innovation and S's diagonal (design.md §5.3)
        for a in range(m):
            out[2 + a] = y[a]
            out[5 + a] = S[a, a]
    Si = np.empty((m, m))
    if not _inv_small(S, Si):                 # singular / non-finite S: skipped, out[1] = -1
        out[0] = np.nan
        out[1] = -1.0
        return
    nis = 0.0
    for a in range(m):
        for b in range(m):
            nis += y[a] * Si[a, b] * y[b]
    out[0] = nis
    if not (nis <= gate):                     # also rejects NaN
        out[1] = 0.0
        return
    out[1] = 1.0
    K = _times_small(PHt, Si)                 # K = P Hᵀ S⁻¹
    dx = np.zeros(n)
    for i in range(n):
        for a in range(m):
            dx[i] += K[i, a] * y[a]
    AP = P.copy()                             # A P = P - K (P Hᵀ)ᵀ
    for i in range(n):
        for j in range(n):
            s = 0.0
            for a in range(m):
                s += K[i, a] * PHt[j, a]
            AP[i, j] -= s
    APHt = _times_Ht(AP, H)
    KR = _times_small(K, R)
    for i in range(n):
        for j in range(i, n):
            s = AP[i, j]
            for a in range(m):
                s += -APHt[i, a] * K[j, a] + KR[i, a] * K[j, a]
            s2 = AP[j, i]
            for a in range(m):
                s2 += -APHt[j, a] * K[i, a] + KR[j, a] * K[i, a]
            v = 0.5 * (s + s2)
            P[i, j] = v
            P[j, i] = v
    inject_reset(xn, P, dx)


@njit(cache=True)
def fuse_fix(xn, P, z, r_diag, dt_off, gate, out):
    """Position fix measured ``dt_off`` [s] (≤ 0) from the filter epoch:
    ``h = p + v dt_off``, ``H = [I, I dt_off, 0, 0, 0]``."""
    H = np.zeros((3, N_ERR))
    R = np.zeros((3, 3))
    y = np.empty(3)
    for i in range(3):
        H[i, i] = 1.0
        H[i, 3 + i] = dt_off
        R[i, i] = r_diag[i]
        y[i] = z[i] - (xn[i] + xn[3 + i] * dt_off)
    _fuse(xn, P, H, y, R, gate, out)


@njit(cache=True)
def fuse_mag(xn, P, z, m_W, r, gyro, dt_off, gate, out):
    """3-axis magnetometer: ``h = (I - [w]×) u`` with ``u = R_WBᵀ m_W``, ``w = (ω_m - b_g) dt_off``."""
    Rm = np.empty((3, 3))
    _R_of_q(xn, Rm)
    u0 = Rm[0, 0] * m_W[0] + Rm[1, 0] * m_W[1] + Rm[2, 0] * m_W[2]
    u1 = Rm[0, 1] * m_W[0] + Rm[1, 1] * m_W[1] + Rm[2, 1] * m_W[2]
    u2 = Rm[0, 2] * m_W[0] + Rm[1, 2] * m_W[1] + Rm[2, 2] * m_W[2]
    wx, wy, wz = (gyro[0] - xn[10]) * dt_off, (gyro[1] - xn[11]) * dt_off, (gyro[2] - xn[12]) * dt_off
    h0 = u0 - (wy * u2 - wz * u1)
    h1 = u1 - (wz * u0 - wx * u2)
    h2 = u2 - (wx * u1 - wy * u0)
    # H_θ = (I - [w]×) [u]×,  H_bg = -dt_off [u]×  (w = (ω_m - b_g) dt_off)
    U = np.array([[0.0, -u2, u1], [u2, 0.0, -u0], [-u1, u0, 0.0]])
    Wm = np.array([[1.0, wz, -wy], [-wz, 1.0, wx], [wy, -wx, 1.0]])
    H = np.zeros((3, N_ERR))
    for i in range(3):
        for j in range(3):
            H[i, 6 + j] = Wm[i, 0] * U[0, j] + Wm[i, 1] * U[1, j] + Wm[i, 2] * U[2, j]
            H[i, 9 + j] = -dt_off * U[i, j]
    R = np.zeros((3, 3))
    for i in range(3):
        R[i, i] = r
    y = np.array([z[0] - h0, z[1] - h1, z[2] - h2])
    _fuse(xn, P, H, y, R, gate, out)


@njit(cache=True)
def fuse_baro(xn, P, alt, r, dt_off, gate, out):
    """Barometric altitude (already offset-corrected): ``h = p_z + v_z dt_off``."""
    H = np.zeros((1, N_ERR))
    H[0, 2] = 1.0
    H[0, 5] = dt_off
    R = np.full((1, 1), r)
    y = np.array([alt - (xn[2] + xn[5] * dt_off)])
    _fuse(xn, P, H, y, R, gate, out)


# --- numpy reference builders (filterpy backend, tests) ---------------------------------------

def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _quat_R(xn) -> np.ndarray:
    return quat_to_R(xn[I_Q:I_Q + 4])


def F_matrix(xn, gyro, accel, dt) -> np.ndarray:
    """Reference ``F = I + A dt`` (15x15) at the nominal state ``xn`` (module docstring)."""
    R = _quat_R(xn)
    a = np.asarray(accel) - xn[I_BA:I_BA + 3]
    w = np.asarray(gyro) - xn[I_BG:I_BG + 3]
    F = np.eye(N_ERR)
    F[E_P:E_P + 3, E_V:E_V + 3] = np.eye(3) * dt
    F[E_V:E_V + 3, E_TH:E_TH + 3] = -R @ _skew(a) * dt
    F[E_V:E_V + 3, E_BA:E_BA + 3] = -R * dt
    F[E_TH:E_TH + 3, E_TH:E_TH + 3] = np.eye(3) - _skew(w) * dt
    F[E_TH:E_TH + 3, E_BG:E_BG + 3] = -np.eye(3) * dt
    return F


def Q_diag(gyro_noise, accel_noise, gyro_bias_rw, accel_bias_rw, dt) -> np.ndarray:
    """Diagonal of the discrete process noise Q (15,) for an IMU period ``dt`` [s]."""
    q = np.zeros(N_ERR)
    q[E_V:E_V + 3] = (accel_noise * dt) ** 2
    q[E_TH:E_TH + 3] = (gyro_noise * dt) ** 2
    q[E_BG:E_BG + 3] = gyro_bias_rw ** 2 * dt
    q[E_BA:E_BA + 3] = accel_bias_rw ** 2 * dt
    return q


def h_fix(xn, dt_off: float = 0.0) -> np.ndarray:
    return xn[I_P:I_P + 3] + xn[I_V:I_V + 3] * dt_off


def H_fix(xn, dt_off: float = 0.0) -> np.ndarray:
    H = np.zeros((3, N_ERR))
    H[:, E_P:E_P + 3] = np.eye(3)
    H[:, E_V:E_V + 3] = np.eye(3) * dt_off
    return H


def h_mag(xn, m_W, gyro=(0.0, 0.0, 0.0), dt_off: float = 0.0) -> np.ndarray:
    u = _quat_R(xn).T @ np.asarray(m_W)
    w = (np.asarray(gyro) - xn[I_BG:I_BG + 3]) * dt_off
    return u - np.cross(w, u)


def H_mag(xn, m_W, gyro=(0.0, 0.0, 0.0), dt_off: float = 0.0) -> np.ndarray:
    u = _quat_R(xn).T @ np.asarray(m_W)
    w = (np.asarray(gyro) - xn[I_BG:I_BG + 3]) * dt_off
    H = np.zeros((3, N_ERR))
    H[:, E_TH:E_TH + 3] = (np.eye(3) - _skew(w)) @ _skew(u)
    H[:, E_BG:E_BG + 3] = -dt_off * _skew(u)
    return H


def h_baro(xn, dt_off: float = 0.0) -> np.ndarray:
    return np.array([xn[2] + xn[5] * dt_off])


def H_baro(xn, dt_off: float = 0.0) -> np.ndarray:
    H = np.zeros((1, N_ERR))
    H[0, 2] = 1.0
    H[0, 5] = dt_off
    return H


def reset_jacobian(dtheta) -> np.ndarray:
    """G of the error reset (15x15)."""
    G = np.eye(N_ERR)
    G[E_TH:E_TH + 3, E_TH:E_TH + 3] = np.eye(3) - _skew(0.5 * np.asarray(dtheta))
    return G
