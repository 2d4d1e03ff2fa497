"""6-DOF rigid-body dynamics of the Navig8 with every force and moment term (design.md §3.2-3.4).

State ``x`` (13,): ``pos_W`` [0:3] m, ``vel_W`` [3:6] m/s (world z-up), ``q_WB`` [6:10]
(unit, scalar first), ``omega_B`` [10:13] rad/s. Actuators ``act`` (5,): ``(ω1, ω2, ω3, α1, α3)``
(:mod:`sitl.actuators`). Equations, with ``n_i`` the rotor axes of §3.2::

    F_i = k_T ω_i² n_i (i = 1, 3),   F_2 = k_T2 ω2|ω2| e_z (clamped >= 0 if the tail is not reversible)
    τ_i = p_i × F_i + s_i k_To,i ω_i² n_i,   s1 = +1, s3 = -1, s2 = +1 (tail: k_To2 ω2², any sign)
    F_B = Σ F_i + F_ext + F_contact,   τ_B = Σ τ_i + τ_contact                        (§3.3)
    ṙ = v,  m v̇ = R_WB F_B − m g e_z,  q̇ = ½ q ⊗ (0, Ω),  I Ω̇ = τ_B − Ω × (I Ω)      (§3.4)
    I = [[Ixx, 0, −Ixz], [0, Iyy, 0], [−Ixz, 0, Izz]]

``F_ext`` is a body-frame force at the CoM (wind), held over a link step; the contact
wrench is :mod:`sitl.ground`'s. The specific force is ``F_B / m``.

Accelerometer: :meth:`Dynamics.advance` returns the specific force *averaged over the link
step* (the RK4 stages' values with RK4's weights, over every substep: the step's body-frame
delta velocity over its length), as an IMU's integrating, anti-aliased output is and as PX4's
EKF2 consumes it (delta velocities). A point sample at the end of each 10 ms step aliases the
millisecond contact spikes of a touchdown into the 100 Hz IMU stream, and the estimator, which
integrates the samples, then jumps off the position fix (a run of rejected fixes at every
landing). The inertial acceleration ``acc`` stays the final state's (the truth of
HIL_STATE_QUATERNION).

Integration: fixed-step classical RK4 at the physics rate; the quaternion is normalised
after every step. The actuators advance by their exact discretisation (:mod:`sitl.actuators`)
once per step, and the RK4 stages see the same discretisation evaluated at the start, the
midpoint and the end of the step (the target is constant within a step, so the stages see the
exact actuator trajectory and RK4 keeps its fourth order). ``R_WB`` is built from ``q/|q|``
so the intermediate stages stay orthonormal.

Three implementations of the same right-hand side, tested against each other:

* ``backend="numba"``: the fused scalar kernel :func:`_rhs` / :func:`_advance`, compiled
  with ``@njit(cache=True, fastmath=False)``; one call runs all substeps of a link step.
* ``backend="python"``: the very same scalar source run by CPython (no numba).
* ``backend="reference"``: :func:`rhs_reference`, readable numpy written from design.md's
  vectors (rotor_axes, cross products, the inertia matrix, :func:`sitl.ground.contact_wrench`).

``bench/plant.py`` measures all three.
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit

from autopilot.model.airframe import Airframe
from autopilot.model.frames import quat_to_R
from autopilot.model.rotor import pitch_ratios
from sitl.actuators import ActuatorParams, actuator_step
from sitl.ground import GroundParams, contact_wrench

__all__ = ["N_STATE", "N_ACT", "pack_constants", "Dynamics", "rhs_reference", "BACKENDS"]

N_STATE = 13
#: actuator state length: (ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)
N_ACT = 8
BACKENDS = ("numba", "python", "reference")

# --- indices into the constants array built once by pack_constants ----------------------------
P_M, P_G, P_KT, P_KTO, P_KT2, P_KTO2 = 0, 1, 2, 3, 4, 5
P_A, P_B, P_C, P_D, P_E, P_SG, P_CG = 6, 7, 8, 9, 10, 11, 12
P_I, P_IINV = 13, 22  # 3x3 row-major each
P_TAIL_REV, P_GND_ON, P_KF, P_CF, P_MU, P_VEPS, P_NFEET, P_FEET = 31, 32, 33, 34, 35, 36, 37, 38
N_FEET_MAX = 4
P_WMAX, P_W2MAX, P_TILTMAX, P_MTAU, P_STAU, P_SRATE = 50, 51, 52, 53, 54, 55
#: blades (design.md §3.8): main and tail, 6 each (θ0, σa, C_T0, C_Q0, σC_d0/8, θ_s)
P_BLADE_MAIN, P_BLADE_TAIL = 56, 62
#: pitch servo: τ_p, rate; the offsets' range per rotor (lo1, lo2, lo3, hi1, hi2, hi3)
P_PTAU, P_PRATE, P_PLO, P_PHI = 68, 69, 70, 73
N_PRM = 76


def pack_constants(af: Airframe, ground: GroundParams) -> np.ndarray:
    """Every constant the kernel needs, as one float64 array (indices ``P_*`` above)."""
    p = np.zeros(N_PRM)
    p[P_M], p[P_G] = af.mass, af.gravity
    p[P_KT], p[P_KTO], p[P_KT2], p[P_KTO2] = af.k_T_main, af.k_To_main, af.k_T_tail, af.k_To_tail
    p[P_A], p[P_B], p[P_C], p[P_D], p[P_E] = af.a, af.b, af.c, af.d, af.e
    p[P_SG], p[P_CG] = math.sin(af.dihedral), math.cos(af.dihedral)
    p[P_I:P_I + 9] = af.inertia.ravel()
    p[P_IINV:P_IINV + 9] = af.inertia_inv.ravel()
    p[P_TAIL_REV] = 1.0 if af.tail_reversible else 0.0
    feet = ground.feet_B
    p[P_GND_ON] = 1.0 if ground.enabled else 0.0
    p[P_KF] = ground.stiffness / len(feet)
    p[P_CF] = ground.damping / len(feet)
    p[P_MU], p[P_VEPS], p[P_NFEET] = ground.friction, ground.friction_speed, len(feet)
    p[P_FEET:P_FEET + 3 * len(feet)] = feet.ravel()
    p[P_WMAX], p[P_W2MAX], p[P_TILTMAX] = af.omega_main_max, af.omega_tail_max, af.tilt_max
    p[P_MTAU], p[P_STAU], p[P_SRATE] = af.motor_tau, af.servo_tau, af.servo_rate_max
    for base, bl in ((P_BLADE_MAIN, af.blade_main), (P_BLADE_TAIL, af.blade_tail)):
        p[base:base + 6] = (bl.theta0, bl.sigma_a, bl.ct0, bl.cq0, bl.profile, bl.theta_stall)
    ap = ActuatorParams.from_airframe(af)
    p[P_PTAU], p[P_PRATE] = af.pitch_tau, af.pitch_rate_max
    p[P_PLO:P_PLO + 3] = ap.dbeta_lo
    p[P_PHI:P_PHI + 3] = ap.dbeta_hi
    return p


@njit(cache=True, fastmath=False)
def _ratios(db, prm, base):
    return pitch_ratios(db, prm[base], prm[base + 1], prm[base + 2], prm[base + 3], prm[base + 4],
                        prm[base + 5])


# --- the fused scalar kernel ------------------------------------------------------------------

@njit(cache=True, fastmath=False)
def _rhs(x, act, prm, fext, dx, sf):
    """Right-hand side ``dx = f(x, act)`` and the specific force ``sf`` (B), scalar form."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    r00 = 1.0 - s * (qy * qy + qz * qz)
    r01 = s * (qx * qy - qw * qz)
    r02 = s * (qx * qz + qw * qy)
    r10 = s * (qx * qy + qw * qz)
    r11 = 1.0 - s * (qx * qx + qz * qz)
    r12 = s * (qy * qz - qw * qx)
    r20 = s * (qx * qz - qw * qy)
    r21 = s * (qy * qz + qw * qx)
    r22 = 1.0 - s * (qx * qx + qy * qy)
    wp, wq, wr = x[10], x[11], x[12]
    w1, w2, w3 = act[0], act[1], act[2]
    sa1, ca1, sa3, ca3 = math.sin(act[3]), math.cos(act[3]), math.sin(act[4]), math.cos(act[4])
    sg, cg = prm[P_SG], prm[P_CG]
    a, b, c, d = prm[P_A], prm[P_B], prm[P_C], prm[P_D]  # e drops out: F2 is along e_z
    # blade pitch (§3.8): thrust and torque ratios, exactly 1 at the nominal pitch
    gt1, gq1 = _ratios(act[5], prm, P_BLADE_MAIN)
    gt2, gq2 = _ratios(act[6], prm, P_BLADE_TAIL)
    gt3, gq3 = _ratios(act[7], prm, P_BLADE_MAIN)
    # rotor forces (Eq. 3, §3.2 axes)
    kt1, kt2, kt3 = prm[P_KT] * gt1, prm[P_KT2] * gt2, prm[P_KT] * gt3
    t1 = kt1 * w1 * w1
    t3 = kt3 * w3 * w3
    t2 = kt2 * w2 * abs(w2)
    if t2 < 0.0 and prm[P_TAIL_REV] == 0.0:
        t2 = 0.0
    f1x, f1y, f1z = t1 * sa1, -t1 * sg * ca1, t1 * cg * ca1
    f3x, f3y, f3z = t3 * sa3, t3 * sg * ca3, t3 * cg * ca3
    fx = f1x + f3x + fext[0]
    fy = f1y + f3y + fext[1]
    fz = f1z + f3z + t2 + fext[2]
    # moments: p1 x F1 + p3 x F3 + p2 x F2 (p1 = (a, b, c), p3 = (a, -b, c), p2 = (d, 0, e))
    mx = (b * f1z - c * f1y) + (-b * f3z - c * f3y)
    my = (c * f1x - a * f1z) + (c * f3x - a * f3z) - d * t2
    mz = (a * f1y - b * f1x) + (a * f3y + b * f3x)
    # reaction torques s_i k_To w_i^2 n_i (Eq. 4), s1 = +1, s3 = -1, tail +1 whatever its thrust sign
    kq1, kq2, kq3 = prm[P_KTO] * gq1, prm[P_KTO2] * gq2, prm[P_KTO] * gq3
    q1 = kq1 * w1 * w1
    q3 = kq3 * w3 * w3
    mx += q1 * sa1 - q3 * sa3
    my += -q1 * sg * ca1 - q3 * sg * ca3
    mz += q1 * cg * ca1 - q3 * cg * ca3 + kq2 * w2 * w2
    # ground contact (sitl.ground): one-sided spring-damper feet with regularised Coulomb friction
    if prm[P_GND_ON] != 0.0:
        for k in range(int(prm[P_NFEET])):
            px, py, pz = prm[P_FEET + 3 * k], prm[P_FEET + 3 * k + 1], prm[P_FEET + 3 * k + 2]
            zf = x[2] + r20 * px + r21 * py + r22 * pz
            if zf < 0.0:
                cx = wq * pz - wr * py
                cy = wr * px - wp * pz
                cz = wp * py - wq * px
                vx = x[3] + r00 * cx + r01 * cy + r02 * cz
                vy = x[4] + r10 * cx + r11 * cy + r12 * cz
                vz = x[5] + r20 * cx + r21 * cy + r22 * cz
                nf = -prm[P_KF] * zf - prm[P_CF] * vz
                if nf > 0.0:
                    vt = math.sqrt(vx * vx + vy * vy)
                    sc = -prm[P_MU] * nf / max(vt, prm[P_VEPS])
                    gx, gy, gz = sc * vx, sc * vy, nf
                    bx = r00 * gx + r10 * gy + r20 * gz
                    by = r01 * gx + r11 * gy + r21 * gz
                    bz = r02 * gx + r12 * gy + r22 * gz
                    fx += bx
                    fy += by
                    fz += bz
                    mx += py * bz - pz * by
                    my += pz * bx - px * bz
                    mz += px * by - py * bx
    m = prm[P_M]
    sf[0], sf[1], sf[2] = fx / m, fy / m, fz / m
    dx[0], dx[1], dx[2] = x[3], x[4], x[5]
    dx[3] = r00 * sf[0] + r01 * sf[1] + r02 * sf[2]
    dx[4] = r10 * sf[0] + r11 * sf[1] + r12 * sf[2]
    dx[5] = r20 * sf[0] + r21 * sf[1] + r22 * sf[2] - prm[P_G]
    dx[6] = 0.5 * (-qx * wp - qy * wq - qz * wr)
    dx[7] = 0.5 * (qw * wp + qy * wr - qz * wq)
    dx[8] = 0.5 * (qw * wq - qx * wr + qz * wp)
    dx[9] = 0.5 * (qw * wr + qx * wq - qy * wp)
    # I dOmega = tau - Omega x (I Omega)
    i_ = P_I
    hx = prm[i_] * wp + prm[i_ + 1] * wq + prm[i_ + 2] * wr
    hy = prm[i_ + 3] * wp + prm[i_ + 4] * wq + prm[i_ + 5] * wr
    hz = prm[i_ + 6] * wp + prm[i_ + 7] * wq + prm[i_ + 8] * wr
    ux = mx - (wq * hz - wr * hy)
    uy = my - (wr * hx - wp * hz)
    uz = mz - (wp * hy - wq * hx)
    j = P_IINV
    dx[10] = prm[j] * ux + prm[j + 1] * uy + prm[j + 2] * uz
    dx[11] = prm[j + 3] * ux + prm[j + 4] * uy + prm[j + 5] * uz
    dx[12] = prm[j + 6] * ux + prm[j + 7] * uy + prm[j + 8] * uz


@njit(cache=True, fastmath=False)
def _advance(x, act, target, prm, fext, h, n_sub, sf, acc):
    """Advance ``x`` and ``act`` in place by ``n_sub`` RK4 steps of ``h``; then write the
    specific force ``sf`` (B) averaged over the interval (module docstring, "Accelerometer") and
    the inertial acceleration ``acc`` (W) at the final state."""
    motor_decay = math.exp(-h / prm[P_MTAU])
    motor_decay_mid = math.exp(-0.5 * h / prm[P_MTAU])
    servo_gain = 1.0 - math.exp(-h / prm[P_STAU])
    servo_gain_mid = 1.0 - math.exp(-0.5 * h / prm[P_STAU])
    dmax = prm[P_SRATE] * h
    tmax = prm[P_TILTMAX]
    pitch_gain = 1.0 - math.exp(-h / prm[P_PTAU])
    pitch_gain_mid = 1.0 - math.exp(-0.5 * h / prm[P_PTAU])
    pmax = prm[P_PRATE] * h
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    xs = np.empty(N_STATE)
    a1 = np.empty(8)
    am = np.empty(8)
    s0 = s1 = s2 = 0.0  # sum over the substeps of the RK4-weighted stage specific forces
    for _ in range(n_sub):
        for i in range(3):  # exact first-order motor step (end and midpoint of the step)
            a1[i] = target[i] + (act[i] - target[i]) * motor_decay
            am[i] = target[i] + (act[i] - target[i]) * motor_decay_mid
        for i in range(3, 5):  # rate-limited first-order servo step
            dlt = (target[i] - act[i]) * servo_gain
            dlt = min(max(dlt, -dmax), dmax)
            a1[i] = min(max(act[i] + dlt, -tmax), tmax)
            dlt = (target[i] - act[i]) * servo_gain_mid
            dlt = min(max(dlt, -0.5 * dmax), 0.5 * dmax)
            am[i] = min(max(act[i] + dlt, -tmax), tmax)
        for k in range(3):  # rate-limited first-order pitch servo step, within the offsets' range
            i = 5 + k
            lo, hi = prm[P_PLO + k], prm[P_PHI + k]
            dlt = (target[i] - act[i]) * pitch_gain
            dlt = min(max(dlt, -pmax), pmax)
            a1[i] = min(max(act[i] + dlt, lo), hi)
            dlt = (target[i] - act[i]) * pitch_gain_mid
            dlt = min(max(dlt, -0.5 * pmax), 0.5 * pmax)
            am[i] = min(max(act[i] + dlt, lo), hi)
        _rhs(x, act, prm, fext, k1, sf)
        s0, s1, s2 = s0 + sf[0], s1 + sf[1], s2 + sf[2]
        for i in range(N_STATE):
            xs[i] = x[i] + 0.5 * h * k1[i]
        _rhs(xs, am, prm, fext, k2, sf)
        s0, s1, s2 = s0 + 2.0 * sf[0], s1 + 2.0 * sf[1], s2 + 2.0 * sf[2]
        for i in range(N_STATE):
            xs[i] = x[i] + 0.5 * h * k2[i]
        _rhs(xs, am, prm, fext, k3, sf)
        s0, s1, s2 = s0 + 2.0 * sf[0], s1 + 2.0 * sf[1], s2 + 2.0 * sf[2]
        for i in range(N_STATE):
            xs[i] = x[i] + h * k3[i]
        _rhs(xs, a1, prm, fext, k4, sf)
        s0, s1, s2 = s0 + sf[0], s1 + sf[1], s2 + sf[2]
        for i in range(N_STATE):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        qn = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        for i in range(6, 10):
            x[i] /= qn
        for i in range(8):
            act[i] = a1[i]
    _rhs(x, act, prm, fext, k1, sf)
    acc[0], acc[1], acc[2] = k1[3], k1[4], k1[5]
    if n_sub > 0:
        w = 1.0 / (6.0 * n_sub)
        sf[0], sf[1], sf[2] = s0 * w, s1 * w, s2 * w


def _as_python(fn, **overrides):
    """The undecorated source of a jitted function, with jitted callees swapped for theirs."""
    g = dict(fn.py_func.__globals__)
    g.update(overrides)
    return types.FunctionType(fn.py_func.__code__, g, fn.py_func.__name__, fn.py_func.__defaults__)


_ratios_py = _as_python(_ratios, pitch_ratios=pitch_ratios.py_func)
_rhs_py = _as_python(_rhs, _ratios=_ratios_py)
_advance_py = _as_python(_advance, _rhs=_rhs_py)


# --- readable numpy reference -----------------------------------------------------------------

def rhs_reference(x: np.ndarray, act: np.ndarray, af: Airframe, ground: GroundParams,
                  force_ext_B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """design.md §3.3-3.4 written with vectors. Returns ``(dx (13,), specific_force_B (3,))``."""
    pos, vel, q, om = x[0:3], x[3:6], x[6:10], x[10:13]
    R = quat_to_R(q / np.linalg.norm(q))
    w1, w2, w3, a1, a3, db1, db2, db3 = act
    (gt1, gq1), (gt2, gq2), (gt3, gq3) = (af.blade_main.ratios(db1), af.blade_tail.ratios(db2),
                                          af.blade_main.ratios(db3))
    n1, n2, n3 = af.rotor_axes(a1, a3)
    t2 = af.k_T_tail * gt2 * w2 * abs(w2)
    if not af.tail_reversible:
        t2 = max(t2, 0.0)
    F1, F2, F3 = af.k_T_main * gt1 * w1**2 * n1, t2 * n2, af.k_T_main * gt3 * w3**2 * n3
    tau = (np.cross(af.p1, F1) + af.k_To_main * gq1 * w1**2 * n1
           + np.cross(af.p3, F3) - af.k_To_main * gq3 * w3**2 * n3
           + np.cross(af.p2, F2) + af.k_To_tail * gq2 * w2**2 * n2)
    fc, tc = contact_wrench(pos, vel, R, om, ground)
    F = F1 + F2 + F3 + np.asarray(force_ext_B, dtype=float) + fc
    tau = tau + tc
    sf = F / af.mass
    I = af.inertia
    dx = np.empty(N_STATE)
    dx[0:3] = vel
    dx[3:6] = R @ sf - np.array([0.0, 0.0, af.gravity])
    w, qx, qy, qz = q
    p, qq, r = om
    dx[6:10] = 0.5 * np.array([-qx * p - qy * qq - qz * r, w * p + qy * r - qz * qq,
                               w * qq - qx * r + qz * p, w * r + qx * qq - qy * p])
    dx[10:13] = np.linalg.solve(I, tau - np.cross(om, I @ om))
    return dx, sf


def _advance_reference(x, act, target, af, ground, actp, fext, h, n_sub, sf, acc):
    sf_sum = np.zeros(3)  # the accelerometer: the interval's mean specific force (RK4 weights)
    for _ in range(n_sub):
        a1 = actuator_step(act, target, actp, h)
        am = actuator_step(act, target, actp, 0.5 * h)
        k1, f1 = rhs_reference(x, act, af, ground, fext)
        k2, f2 = rhs_reference(x + 0.5 * h * k1, am, af, ground, fext)
        k3, f3 = rhs_reference(x + 0.5 * h * k2, am, af, ground, fext)
        k4, f4 = rhs_reference(x + h * k3, a1, af, ground, fext)
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[6:10] /= np.linalg.norm(x[6:10])
        act[:] = a1
        sf_sum += (f1 + 2.0 * f2 + 2.0 * f3 + f4) / 6.0
    dx, sfe = rhs_reference(x, act, af, ground, fext)
    sf[:] = sf_sum / n_sub if n_sub > 0 else sfe
    acc[:] = dx[3:6]


class Dynamics:
    """The plant's integrator: one of three equivalent backends (module docstring).

    Parameters
    ----------
    airframe : vehicle constants.
    ground : contact parameters.
    rate_hz : physics rate [Hz] (step ``h = 1 / rate_hz``).
    backend : ``"numba"`` (default), ``"python"`` or ``"reference"``.
    """

    def __init__(self, airframe: Airframe, ground: GroundParams, rate_hz: float, backend: str = "numba"):
        if backend not in BACKENDS:
            raise ValueError(f"unknown dynamics backend {backend!r}; expected one of {BACKENDS}")
        if not rate_hz > 0:
            raise ValueError(f"physics rate must be > 0, got {rate_hz!r}")
        self.airframe = airframe
        self.ground = ground
        self.backend = backend
        self.h = 1.0 / float(rate_hz)
        self.prm = pack_constants(airframe, ground)
        self.actuator_params = ActuatorParams.from_airframe(airframe)
        self._sf = np.zeros(3)
        self._acc = np.zeros(3)

    def advance(self, x: np.ndarray, act: np.ndarray, target: np.ndarray, force_ext_B: np.ndarray,
                n_sub: int) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``x`` (13,) and ``act`` (8,) **in place** by ``n_sub`` physics steps with the
        actuator ``target`` (8,) and the external body force ``force_ext_B`` [N] held.

        Returns copies of the specific force in B [m/s²] and the inertial acceleration in W
        [m/s²] at the final state.
        """
        fext = np.ascontiguousarray(force_ext_B, dtype=np.float64)
        tgt = np.ascontiguousarray(target, dtype=np.float64)
        if act.shape != (N_ACT,) or tgt.shape != (N_ACT,):
            raise ValueError(f"actuator state and target must have shape ({N_ACT},), got {act.shape} and "
                             f"{tgt.shape}")
        if self.backend == "numba":
            _advance(x, act, tgt, self.prm, fext, self.h, int(n_sub), self._sf, self._acc)
        elif self.backend == "python":
            _advance_py(x, act, tgt, self.prm, fext, self.h, int(n_sub), self._sf, self._acc)
        else:
            _advance_reference(x, act, tgt, self.airframe, self.ground, self.actuator_params, fext,
                               self.h, int(n_sub), self._sf, self._acc)
        return self._sf.copy(), self._acc.copy()

    def derivatives(self, x: np.ndarray, act: np.ndarray, force_ext_B: np.ndarray) -> tuple[np.ndarray,
                                                                                            np.ndarray]:
        """``(dx (13,), specific_force_B (3,))`` at one state, with this backend's RHS."""
        fext = np.ascontiguousarray(force_ext_B, dtype=np.float64)
        if np.shape(act) != (N_ACT,):
            raise ValueError(f"actuator state must have shape ({N_ACT},), got {np.shape(act)}")
        if self.backend == "reference":
            return rhs_reference(np.asarray(x, float), np.asarray(act, float), self.airframe, self.ground,
                                 fext)
        dx, sf = np.empty(N_STATE), np.empty(3)
        fn = _rhs if self.backend == "numba" else _rhs_py
        fn(np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(act, dtype=np.float64),
           self.prm, fext, dx, sf)
        return dx, sf
