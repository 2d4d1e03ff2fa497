"""Frames, rotations and the NED/FRD <-> paper-frame conversion (design.md §2).

The paper works in a z-up world W (x north, y west, z up) and a forward-left-up body
frame B. MAVLink is NED / FRD. The two are related by a rotation of pi about x on both
sides, D = diag(1, -1, -1):

    v_NED = D v_W,   v_FRD = D v_B,   R_NED_FRD = D R_WB D
    phi_FRD = phi,   theta_FRD = -theta,   psi_NED = -psi

This module is the only place that conversion is written. Every function is pure.

Conventions, defined once here for the whole project:

* quaternions are Hamilton, scalar first ``(w, x, y, z)``; ``q_WB`` rotates body vectors
  into the world: ``v_W = R(q_WB) v_B``. MAVLink's attitude quaternions use the same
  order for FRD -> NED.
* Euler angles are ZYX (yaw psi, then pitch theta, then roll phi):
  ``R_WB = Rz(psi) Ry(theta) Rx(phi)`` (paper Eq. 1 transposed). In W/B a positive theta
  lowers the nose and a positive psi turns the nose toward +y (west).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "D",
    "wrap_pi_neg",
    "wrap_pi_pos",
    "ned_from_w",
    "w_from_ned",
    "frd_from_b",
    "b_from_frd",
    "euler_ned_from_w",
    "euler_w_from_ned",
    "quat_ned_from_w",
    "quat_w_from_ned",
    "quat_mul",
    "quat_conj",
    "quat_normalize",
    "quat_from_rotvec",
    "quat_to_R",
    "R_to_quat",
    "R_from_euler",
    "euler_from_R",
    "quat_from_euler",
    "euler_from_quat",
    "pitch_from_quat",
    "euler_rate_matrix",
    "euler_rate_matrix_inv",
    "skew",
]

#: The pi-about-x rotation between the paper frames and NED/FRD (its own inverse).
D = np.diag([1.0, -1.0, -1.0])
_D = np.array([1.0, -1.0, -1.0])


# --- vectors ------------------------------------------------------------------------------

def wrap_pi_neg(a: float) -> float:
    """An angle wrapped to [−π, π) [rad]: the ±π boundary goes to −π (a value within rounding
    below −π can give +π). The heading of the generated references (the navigator's profiles,
    the offboard tracker)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def wrap_pi_pos(a: float) -> float:
    """An angle wrapped to (−π, π] [rad]: the ±π boundary goes to +π. The attitude controller's
    heading error."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w < 0.0:
        w += 2.0 * math.pi
    w -= math.pi
    return math.pi if w == -math.pi else w


def ned_from_w(v_W) -> np.ndarray:
    """World z-up vector(s) -> NED: (x, y, z)_NED = (x, -y, -z)_W. Works on (..., 3)."""
    return np.asarray(v_W, dtype=float) * _D


def w_from_ned(v_NED) -> np.ndarray:
    """NED vector(s) -> world z-up (the same map: D is its own inverse)."""
    return np.asarray(v_NED, dtype=float) * _D


def frd_from_b(v_B) -> np.ndarray:
    """Body forward-left-up vector(s) (gyro, specific force, field) -> FRD."""
    return np.asarray(v_B, dtype=float) * _D


def b_from_frd(v_FRD) -> np.ndarray:
    """FRD vector(s) -> body forward-left-up."""
    return np.asarray(v_FRD, dtype=float) * _D


# --- attitude across the boundary ---------------------------------------------------------

def euler_ned_from_w(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """Paper-frame ZYX Euler angles -> MAVLink (FRD/NED) roll, pitch, yaw [rad]."""
    return phi, -theta, -psi


def euler_w_from_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """MAVLink roll, pitch, yaw -> paper-frame (phi, theta, psi) [rad]."""
    return roll, -pitch, -yaw


def quat_ned_from_w(q_WB) -> np.ndarray:
    """q_WB (paper frames) -> q_NED_FRD: conjugation by the pi-about-x rotation flips y, z."""
    q = np.asarray(q_WB, dtype=float)
    return np.array([q[0], q[1], -q[2], -q[3]])


def quat_w_from_ned(q_NED_FRD) -> np.ndarray:
    """q_NED_FRD (MAVLink) -> q_WB (paper frames)."""
    q = np.asarray(q_NED_FRD, dtype=float)
    return np.array([q[0], q[1], -q[2], -q[3]])


# --- quaternion algebra -------------------------------------------------------------------

def quat_mul(p, q) -> np.ndarray:
    """Hamilton product p ⊗ q, scalar first."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ])


def quat_conj(q) -> np.ndarray:
    """Conjugate (= inverse for a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_normalize(q) -> np.ndarray:
    """Unit quaternion with a non-negative scalar part (a canonical sign)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_from_rotvec(rv) -> np.ndarray:
    """Quaternion of the rotation vector ``rv`` (axis * angle) [rad]."""
    rv = np.asarray(rv, dtype=float)
    ang = float(np.linalg.norm(rv))
    if ang < 1e-12:
        return quat_normalize(np.array([1.0, 0.5 * rv[0], 0.5 * rv[1], 0.5 * rv[2]]))
    s = math.sin(0.5 * ang) / ang
    return np.array([math.cos(0.5 * ang), rv[0] * s, rv[1] * s, rv[2] * s])


def quat_to_R(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (scalar first): v_W = R v_B for q = q_WB."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def R_to_quat(R) -> np.ndarray:
    """Unit quaternion (scalar first, w >= 0) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    return quat_normalize(np.array(q))


# --- Euler angles (ZYX) -------------------------------------------------------------------

def R_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """R_WB = Rz(psi) Ry(theta) Rx(phi); first row (c0 cψ, sφ sθ cψ - cφ sψ, cφ sθ cψ + sφ sψ)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array([
        [ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
        [-st, sf * ct, cf * ct],
    ])


def euler_from_R(R) -> tuple[float, float, float]:
    """(phi, theta, psi) of R_WB = Rz Ry Rx; theta in [-pi/2, pi/2]."""
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    phi = math.atan2(R[2, 1], R[2, 2])
    psi = math.atan2(R[1, 0], R[0, 0])
    return phi, theta, psi


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """q_WB of ZYX Euler angles."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return np.array([
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    ])


def pitch_from_quat(w: float, x: float, y: float, z: float) -> float:
    """The theta of :func:`euler_from_quat` alone (the same operations)."""
    return math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))


def euler_from_quat(q) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) of q_WB."""
    w, x, y, z = q
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """J(ϑ) of paper Eq. 2: (φ̇, θ̇, ψ̇) = J Ω, Ω the body rates. Singular at θ = ±90°."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return np.array([
        [1.0, sf * tt, cf * tt],
        [0.0, cf, -sf],
        [0.0, sf / ct, cf / ct],
    ])


def euler_rate_matrix_inv(phi: float, theta: float) -> np.ndarray:
    """J⁻¹(ϑ): Ω = J⁻¹ ϑ̇ (defined everywhere)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return np.array([
        [1.0, 0.0, -st],
        [0.0, cf, sf * ct],
        [0.0, -sf, cf * ct],
    ])


def skew(v) -> np.ndarray:
    """Cross-product matrix: skew(a) @ b == a × b."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
