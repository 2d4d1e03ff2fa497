"""Control allocation: [L M N X Z] → U → actuators → normalised channels (design.md §4.1, §6.1).

Paper Eq. 9-10 with the effectiveness K of :mod:`autopilot.model.airframe` (factored once)::

    U = K⁻¹ [L M N X Z]ᵀ,   U = (ω1² cos α1, ω1² sin α1, ω3² cos α3, ω3² sin α3, ω2|ω2|)
    ω1² = √(u1² + u2²), α1 = atan2(u2, u1), ω3² = √(u3² + u4²), α3 = atan2(u4, u3), ω2 = sgn(u5)√|u5|

Limits (all from the airframe and the allocation parameters):

* main rotors: ω_i ≤ ω_max and u1, u3 ≥ (ω_min)² > 0 (the vertical thrust component of a
  rotor never drops below that of ω_min; a rotor never stops in flight);
* tilts: |α_i| ≤ tilt_max;
* tail: |u5| ≤ ω2_max² (reversible tail) or 0 ≤ u5 ≤ ω2_max² (non-reversible).

Saturation priority: **attitude first.** When K⁻¹ v violates a limit, the allocator solves
the bounded weighted least-squares problem

    min ‖W_v (K U − v)‖²   subject to box bounds on U
    (a small primal active-set solver, :func:`bvls_active_set`; scipy.optimize.lsq_linear's
    BVLS as the checked reference)

with the moment rows (L, M, N) weighted ``w_att`` times the force rows (X, Z), so X and Z
give way before L, M, N. Box bounds cannot express the rotor-speed disk √(u1² + u2²) ≤ ω_max²
exactly, so when the first solution leaves the disk the box of that rotor is shrunk to the
rectangle inscribed in the disk at the solution's tilt and the problem is solved once more;
any remaining violation (tilt limits below 90°) is removed by projecting onto the feasible
set (speed scaled down along the tilt, tilt clipped). The result is feasible by construction.
The saturation flag is raised whenever the unconstrained solution was infeasible.

**Eight inputs: rotor speed, tilt and blade pitch** (design.md §4.8). U stays the paper's five
virtual inputs, read as *thrust-equivalent* squared speeds: a rotor makes T_i = k_T g_T(δβ_i) ω_i²,
so its component of U is Ω_i = g_T(δβ_i) ω_i² (the tail's g_T ω2|ω2|). ``mode``
(NI_ALLOC_MODE) splits each Ω_i between speed and pitch:

* 0, speed only (the paper): δβ = 0, ω = √Ω, the code above unchanged (bit for bit);
* 1, pitch only (the paper's option ii): ω at a governed speed (``gov_frac`` ω_max, the tail
  ``gov_frac_tail`` ω2_max), δβ from g_T(δβ) = Ω / ω̂²;
* 2, speed and pitch (option iii): ω* = √Ω, the speed at which the blade sits at its nominal,
  efficient pitch (the tail at least ``tail_min_frac`` ω2_max, turning one way), and δβ from
  g_T(δβ) = Ω / ω̂²: the pitch carries what the slower motor has not reached yet.

ω̂ is the speed the actuator model predicts at the end of the coming step under ω*
(ω̂ = ω* + (ω_model − ω*) e^(−dt/τ_m)); g_T⁻¹ is closed form (:meth:`BladeModel.dbeta_for_thrust_ratio`),
clipped to the pitch range cut at stall. Reaction torques change with pitch: Q_i = k_To g_Q ω_i²
= k_To (g_Q / g_T) Ω_i, so in modes 1 and 2 the k_To entries of rotor i's columns of K are
scaled by h_i = g_Q(δβ_i) / g_T(δβ_i) at the modelled pitch (main rotors; the tail's reaction
torque stays at its nominal coefficient, INDI's increment absorbing the difference), and K⁻¹ v
becomes a solve with that K. The limits on U, and so the attitude-first saturation, are those of
mode 0 in every mode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.optimize import lsq_linear

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorState

#: NI_ALLOC_MODE values: 0 rotor speed only, 1 blade pitch only, 2 speed and pitch (design.md §4.8).
ALLOC_MODES = (0, 1, 2)

_TOL = 1e-9  # relative tolerance of the feasibility test (rounding of the projection)

__all__ = ["ALLOC_MODES", "AllocationLimits", "torque_scaled_K", "AllocationResult", "Allocator",
           "actuators_from_U", "bvls_active_set", "trim_actuator_state"]


@dataclass(frozen=True, slots=True)
class AllocationLimits:
    """Allocation tunables.

    omega_min_frac : minimum main-rotor speed as a fraction of omega_main_max [-].
    w_att : weight of the moment rows relative to the force rows in the WLS problem [-].
    tail_reversible : False forbids negative tail thrust (u5 ≥ 0).
    mode : NI_ALLOC_MODE, 0 speed only, 1 pitch only, 2 speed and pitch (module docstring).
    gov_frac, gov_frac_tail : mode 1's governed speeds, fractions of ω_max and ω2_max [-].
    tail_min_frac : mode 2's least tail speed, a fraction of ω2_max [-].
    w_x_tilt : with a stuck tilt, the X row's weight in the WLS (NI_AL_W_XTILT, design.md §5.4) [-].
    """

    omega_min_frac: float = 0.1
    w_att: float = 1.0e4
    tail_reversible: bool = True
    mode: int = 0
    gov_frac: float = 0.75
    gov_frac_tail: float = 0.4
    tail_min_frac: float = 0.2
    w_x_tilt: float = 0.05


class AllocationResult(NamedTuple):
    """One allocation (an immutable typed tuple: cheaper to build than a frozen dataclass).

    U : (5,) the allocated U (feasible).
    omega1, omega3 : main rotor speeds [rad/s]; omega2 : signed tail speed [rad/s].
    alpha1, alpha3 : tilts [rad].
    cmd : (w1, tail, w3, a1, a3, b1, b2, b3), the normalised channels of design.md §6.1.
    achieved : (5,) K U, the [L M N X Z] the allocation actually makes.
    saturated : True when a limit bit (the WLS path was taken).
    dbeta1, dbeta2, dbeta3 : blade-pitch offsets [rad] (0 in mode 0).
    """

    U: np.ndarray
    omega1: float
    omega2: float
    omega3: float
    alpha1: float
    alpha3: float
    cmd: tuple[float, float, float, float, float, float, float, float]
    achieved: np.ndarray
    saturated: bool
    dbeta1: float = 0.0
    dbeta2: float = 0.0
    dbeta3: float = 0.0


@njit(cache=True)
def _bvls_kernel(AtA, Atb, lb, ub, x0, max_iter):  # pragma: no cover - compiled by numba
    n = x0.shape[0]
    x = np.minimum(np.maximum(x0.copy(), lb), ub)
    act = np.zeros(n, dtype=np.int64)  # −1 at lb, +1 at ub, 0 free
    scale = 1.0
    for i in range(n):
        if x[i] <= lb[i]:
            act[i] = -1
        elif x[i] >= ub[i]:
            act[i] = 1
        scale = max(scale, abs(AtA[i, i]))
    tol = 1e-12 * scale
    idx = np.empty(n, dtype=np.int64)
    for _ in range(max_iter):
        nf = 0
        for i in range(n):
            if act[i] == 0:
                idx[nf] = i
                nf += 1
        p = x.copy()
        if nf > 0:
            M = np.empty((nf, nf))
            r = np.empty(nf)
            for a in range(nf):
                ia = idx[a]
                r[a] = Atb[ia]
                for k in range(n):
                    if act[k] != 0:
                        r[a] -= AtA[ia, k] * x[k]
                for c in range(nf):
                    M[a, c] = AtA[ia, idx[c]]
            sol = np.linalg.solve(M, r)
            for a in range(nf):
                p[idx[a]] = sol[a]
        inside = True
        for a in range(nf):
            k = idx[a]
            if p[k] < lb[k] or p[k] > ub[k]:
                inside = False
        if inside:
            x = p
            g = AtA @ x - Atb  # gradient of ½‖Ax − b‖²
            worst, iw = tol, -1
            for k in range(n):
                v = -g[k] if act[k] == -1 else (g[k] if act[k] == 1 else 0.0)
                if v > worst:
                    worst, iw = v, k
            if iw < 0:
                return x
            act[iw] = 0
            continue
        alpha, j, side = 1.0, -1, 0
        for a in range(nf):
            k = idx[a]
            d = p[k] - x[k]
            if d > 0 and p[k] > ub[k]:
                t = (ub[k] - x[k]) / d
                if t < alpha:
                    alpha, j, side = t, k, 1
            elif d < 0 and p[k] < lb[k]:
                t = (lb[k] - x[k]) / d
                if t < alpha:
                    alpha, j, side = t, k, -1
        for k in range(n):
            x[k] += alpha * (p[k] - x[k])
        if j >= 0:
            x[j] = ub[j] if side == 1 else lb[j]
            act[j] = side
    return np.minimum(np.maximum(x, lb), ub)


@njit(cache=True)
def _solve_small(A, b):  # pragma: no cover - compiled by numba
    """x = A⁻¹ b by Gaussian elimination with partial pivoting (n ≤ a handful): np.linalg.solve's
    answer without its per-call overhead (a few µs at n = 5)."""
    n = b.shape[0]
    M = A.copy()
    x = b.copy()
    for k in range(n):
        p = k
        big = abs(M[k, k])
        for i in range(k + 1, n):
            if abs(M[i, k]) > big:
                big, p = abs(M[i, k]), i
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            x[k], x[p] = x[p], x[k]
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            for j in range(k, n):
                M[i, j] -= f * M[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= M[k, j] * x[j]
        x[k] = s / M[k, k]
    return x


def bvls_active_set(AtA: np.ndarray, Atb: np.ndarray, lb: np.ndarray, ub: np.ndarray, x0: np.ndarray,
                    max_iter: int = 50) -> np.ndarray:
    """min ‖A x − b‖² subject to lb ≤ x ≤ ub, by a primal active-set method on the normal
    equations (AᵀA, Aᵀb given; n ≤ a handful of variables, as in control allocation).

    Starting from ``x0`` (clipped into the box), each iteration solves the equality-
    constrained problem on the free variables; if the solution leaves the box it steps to the
    first bound met and fixes that variable there, otherwise it frees the bound variable whose
    Lagrange multiplier has the wrong sign (KKT), stopping when none has. Compiled with numba
    (``cache=True``): a few µs per call.
    """
    f = np.ascontiguousarray
    return _bvls_kernel(f(AtA, dtype=np.float64), f(Atb, dtype=np.float64), f(lb, dtype=np.float64),
                        f(ub, dtype=np.float64), f(x0, dtype=np.float64), int(max_iter))


def torque_scaled_K(K: np.ndarray, h1: float, h3: float) -> np.ndarray:
    """K with the reaction-torque (k_To) entries of rotor 1's and rotor 3's columns scaled by
    h1 and h3 (module docstring: Q_i = k_To h_i Ω_i)."""
    Kh = K.copy()
    Kh[0, 1] *= h1  # L: k_To u2
    Kh[2, 0] *= h1  # N: k_To cos γ u1
    Kh[0, 3] *= h3  # L: −k_To u4
    Kh[2, 2] *= h3  # N: −k_To cos γ u3
    return Kh


def actuators_from_U(U) -> tuple[float, float, float, float, float]:
    """Eq. 10: U → (ω1, α1, ω3, α3, ω2 signed) [rad/s, rad]."""
    u1, u2, u3, u4, u5 = U.tolist() if isinstance(U, np.ndarray) else (float(v) for v in U)
    w1 = math.sqrt(math.hypot(u1, u2))
    w3 = math.sqrt(math.hypot(u3, u4))
    w2 = math.copysign(math.sqrt(abs(u5)), u5)
    return w1, math.atan2(u2, u1), w3, math.atan2(u4, u3), w2




class Allocator:
    """Allocation of [L M N X Z] demands for one airframe.

    Parameters
    ----------
    airframe : Airframe
        Supplies K, K⁻¹ and the actuator limits.
    limits : AllocationLimits
        Priorities and minimum speed.
    solver : str
        Box-constrained least-squares solver: ``"active-set"`` (:func:`bvls_active_set`, the
        default, numba-compiled, ~100× faster) or ``"scipy"`` (:func:`scipy.optimize.lsq_linear`, BVLS; the
        reference the tests compare with).
    """

    def __init__(self, airframe: Airframe, limits: AllocationLimits, solver: str = "active-set"):
        self.af = airframe
        self.limits = limits
        self.K = airframe.K.copy()
        self.K_inv = airframe.K_inv.copy()
        self.omega_max = airframe.omega_main_max
        self.omega2_max = airframe.omega_tail_max
        self.tilt_max = airframe.tilt_max
        self.r_main = self.omega_max**2                 # max ω² of a main rotor
        self.r_min = (limits.omega_min_frac * self.omega_max) ** 2
        self.r_tail = self.omega2_max**2
        self.tail_reversible = bool(limits.tail_reversible and airframe.tail_reversible)
        self._tan_tilt = math.tan(self.tilt_max) if self.tilt_max < 0.5 * math.pi - 1e-9 else math.inf
        # Normalised WLS problem: U = S ũ, rows weighted.
        self._S = np.array([self.r_main] * 4 + [self.r_tail])
        wv = np.array([limits.w_att] * 3 + [1.0, 1.0])
        self._wv = wv
        self._A = wv[:, None] * self.K * self._S[None, :]
        self._A_inv = np.linalg.inv(self._A)
        self._AtA = self._A.T @ self._A
        self.solver = solver
        if solver not in ("active-set", "scipy"):
            raise ValueError(f"solver must be 'active-set' or 'scipy', got {solver!r}")
        if limits.mode not in ALLOC_MODES:
            raise ValueError(f"allocation mode must be one of {ALLOC_MODES}, got {limits.mode!r}")
        self.mode = int(limits.mode)
        self._blade_m, self._blade_t = airframe.blade_main, airframe.blade_tail
        self._bscale_m, self._bscale_t = self._blade_m.dbeta_scale, self._blade_t.dbeta_scale
        self._w_gov = limits.gov_frac * self.omega_max
        self._w2_gov = limits.gov_frac_tail * self.omega2_max
        self._w2_min = limits.tail_min_frac * self.omega2_max
        self._w_x_tilt = float(limits.w_x_tilt)
        s_tilt = min(1.0, math.sin(self.tilt_max))
        tail_lo = -1.0 if self.tail_reversible else 0.0
        c_min = self.r_min / self.r_main
        self._lb = np.array([c_min, -s_tilt, c_min, -s_tilt, tail_lo])
        self._ub = np.array([1.0, s_tilt, 1.0, s_tilt, 1.0])
        #: U entries held at a failed actuator's measured state (index -> value, U units; design.md
        #: §5.4): the WLS problem then allocates the others around it. Empty: the nominal allocation.
        self.fixed: dict[int, float] = {}
        #: rotors (0 left, 1 tail, 2 right) whose speed is stuck -> its measured speed [rad/s], whose
        #: pitch is stuck -> its measured offset [rad] (design.md §5.4): flown on the other one
        self.stuck_speed: dict[int, float] = {}
        self.stuck_pitch: dict[int, float] = {}
        #: main rotors (0 left, 2 right) whose tilt is stuck -> its measured tilt [rad] (design.md
        #: §5.4): that rotor's pair is constrained to Ω (cos α, sin α), its Ω still free
        self.fixed_tilt: dict[int, float] = {}

    # --- feasibility --------------------------------------------------------------------------
    def _rotor_ok(self, uc: float, us: float) -> bool:
        if uc < self.r_min * (1.0 - _TOL) or math.hypot(uc, us) > self.r_main * (1.0 + _TOL):
            return False
        return abs(us) <= uc * self._tan_tilt * (1.0 + _TOL)

    def feasible(self, U) -> bool:
        """True when U respects every actuator limit."""
        u1, u2, u3, u4, u5 = U.tolist() if isinstance(U, np.ndarray) else U
        if not (self._rotor_ok(u1, u2) and self._rotor_ok(u3, u4)):
            return False
        lo = -self.r_tail if self.tail_reversible else 0.0
        return lo - _TOL * self.r_tail <= u5 <= self.r_tail * (1.0 + _TOL)

    def _project_rotor(self, uc: float, us: float) -> tuple[float, float]:
        """Nearest feasible (u_c, u_s) along the same tilt, tilt clipped to ±tilt_max."""
        alpha = math.atan2(us, uc)
        alpha = max(-self.tilt_max, min(self.tilt_max, alpha))
        r = min(self.r_main, math.hypot(uc, us))
        uc, us = r * math.cos(alpha), r * math.sin(alpha)
        if uc < self.r_min:
            us_max = math.sqrt(self.r_main**2 - self.r_min**2)
            uc, us = self.r_min, math.copysign(min(abs(us), us_max), us)
        return uc, us

    def project(self, U) -> np.ndarray:
        """Project U onto the feasible set (per rotor; tail clipped)."""
        u1, u2 = self._project_rotor(float(U[0]), float(U[1]))
        u3, u4 = self._project_rotor(float(U[2]), float(U[3]))
        lo = -self.r_tail if self.tail_reversible else 0.0
        u5 = max(lo, min(self.r_tail, float(U[4])))
        return np.array([u1, u2, u3, u4, u5])

    # --- the allocation -------------------------------------------------------------------------
    def _box_lsq(self, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, mats=None) -> np.ndarray:
        A, A_inv, AtA = (self._A, self._A_inv, self._AtA) if mats is None else mats
        if self.solver == "scipy":
            return lsq_linear(A, b, bounds=(lb, ub), method="bvls").x
        x0 = np.clip(A_inv @ b, lb, ub)
        return bvls_active_set(AtA, A.T @ b, lb, ub, x0)

    def wls(self, v, K: np.ndarray | None = None) -> np.ndarray:
        """Bounded weighted least squares (attitude rows weighted w_att); a feasible U.
        ``K`` another effectiveness (the pitch-scaled one of modes 1 and 2; default ``self.K``)."""
        b = self._wv * np.asarray(v, dtype=float)
        lb, ub = self._lb.copy(), self._ub.copy()
        for i, val in self.fixed.items():
            lb[i] = ub[i] = val / self._S[i]
        if self.fixed_tilt:
            return self._wls_tilt(b, lb, ub, self.K if K is None else K)
        mats = None
        if K is not None:
            A = self._wv[:, None] * K * self._S[None, :]
            mats = (A, np.linalg.inv(A), A.T @ A)
        x = self._box_lsq(b, lb, ub, mats)
        refine = False
        for i in (0, 2):  # shrink a rotor's box to the rectangle inscribed in its disk
            r = math.hypot(x[i], x[i + 1])
            if r > 1.0 + 1e-12:
                ca, sa = x[i] / r, max(abs(x[i + 1]) / r, _TOL)
                ub[i] = max(lb[i] + _TOL, ca)
                lb[i + 1], ub[i + 1] = -sa, sa
                refine = True
        if refine:
            x = self._box_lsq(b, lb, ub, mats)
        U = self.project(x * self._S)
        for i, val in self.fixed.items():
            U[i] = val
        return U

    def _wls_tilt(self, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, K: np.ndarray) -> np.ndarray:
        """The WLS of :meth:`wls` with stuck tilts (design.md §5.4): rotor j's normalised pair
        (x_j, x_j+1) = ρ (cos α, sin α), one variable ρ ∈ [c_min / cos α, 1] in place of two, so the
        speed of that rotor is still allocated; the other entries as in :meth:`wls`. The X row is
        weighted ``w_x_tilt`` (NI_AL_W_XTILT): the moments and Z are met first, the x force is what
        is given up."""
        A = self._wv[:, None] * K * self._S[None, :]
        A[3] *= self._w_x_tilt       # four signals for five demands: X is the one given up
        b = b.copy()
        b[3] *= self._w_x_tilt
        cols: list[np.ndarray] = []
        lo: list[float] = []
        hi: list[float] = []
        back: list[tuple[int, ...]] = []     # per variable z_k: the x indices it sets
        tilt = self.fixed_tilt
        for i in range(5):
            if i - 1 in tilt and i - 1 in (0, 2):
                continue
            if i in tilt and i in (0, 2):
                a = tilt[i]
                ca, sa = math.cos(a), math.sin(a)
                cols.append(A[:, i] * ca + A[:, i + 1] * sa)
                lo.append(min(1.0, self._lb[i] / max(ca, 1e-6)))
                hi.append(1.0)
                back.append((i, i + 1))
            else:
                cols.append(A[:, i])
                lo.append(lb[i])
                hi.append(ub[i])
                back.append((i,))
        Ar = np.column_stack(cols)
        zlb, zub = np.array(lo), np.array(hi)
        AtA = Ar.T @ Ar
        Atb = Ar.T @ b
        z0 = np.clip(np.linalg.lstsq(Ar, b, rcond=None)[0], zlb, zub)
        z = bvls_active_set(AtA, Atb, zlb, zub, z0)
        for k, idx in enumerate(back):   # shrink a free rotor's box to the rectangle in its disk
            if len(idx) == 1 and idx[0] in (0, 2) and k + 1 < len(back) and back[k + 1] == (idx[0] + 1,):
                r = math.hypot(z[k], z[k + 1])
                if r > 1.0 + 1e-12:
                    ca, sa = z[k] / r, max(abs(z[k + 1]) / r, _TOL)
                    zub[k] = max(zlb[k] + _TOL, ca)
                    zlb[k + 1], zub[k + 1] = -sa, sa
                    z = bvls_active_set(AtA, Atb, zlb, zub, np.clip(z, zlb, zub))
        x = np.empty(5)
        for k, idx in enumerate(back):
            if len(idx) == 2:
                a = tilt[idx[0]]
                x[idx[0]], x[idx[1]] = z[k] * math.cos(a), z[k] * math.sin(a)
            else:
                x[idx[0]] = z[k]
        U = self.project(x * self._S)
        for i, val in self.fixed.items():
            U[i] = val
        return U

    def allocate(self, v, model=None) -> AllocationResult:
        """Allocate the demand ``v`` = [L M N X Z] (N·m, N); see the module docstring.

        ``model`` the INDI actuator model (:class:`autopilot.control.actuator_model.ActuatorModel`:
        its speeds, pitch offsets and motor decay), used by modes 1 and 2 (None: at steady state)."""
        if self.stuck_speed or self.stuck_pitch or ((self.fixed or self.fixed_tilt) and self.mode != 0):
            return self._allocate_failed(v, model)  # a failed actuator's state always held (§5.4)
        if self.mode != 0:
            return self._allocate_vpp(v, model)
        U = self.K_inv.dot(v)  # Eq. 9 (ndarray.dot: bit-identical to @ here, half its call cost)
        if self.fixed or self.fixed_tilt:  # around a failed actuator (design.md §5.4): saturated if not met
            U = self.wls(v)
            achieved = self.K.dot(U)
            err = np.abs(achieved - np.asarray(v, dtype=float))
            return self.result_from_U(U, achieved, bool(np.any(err > 1e-3 * (1.0 + np.abs(v)))))
        saturated = not self.feasible(U)
        if saturated:
            U = self.wls(v)
            achieved = self.K.dot(U)
        else:
            achieved = np.array(v, dtype=float)  # a copy of the demand
        return self.result_from_U(U, achieved, saturated)

    def result_from_U(self, U, achieved, saturated: bool) -> AllocationResult:
        """Actuators and normalised channels of a feasible U."""
        w1, a1, w3, a3, w2 = actuators_from_U(U)
        cmd = (w1 / self.omega_max, w2 / self.omega2_max, w3 / self.omega_max,
               a1 / self.tilt_max, a3 / self.tilt_max, 0.0, 0.0, 0.0)
        return AllocationResult(U=U, omega1=w1, omega2=w2, omega3=w3, alpha1=a1, alpha3=a3, cmd=cmd,
                                achieved=achieved, saturated=saturated)

    # --- blade pitch: modes 1 and 2 (module docstring) ------------------------------------------
    def torque_ratios(self, db1: float, db3: float) -> tuple[float, float]:
        """h1, h3 = g_Q / g_T of the main rotors at the pitch offsets [rad] (g_T floored at 0.05)."""
        gt1, gq1 = self._blade_m.ratios(db1)
        gt3, gq3 = self._blade_m.ratios(db3)
        return gq1 / max(gt1, 0.05), gq3 / max(gt3, 0.05)

    def _pitch_scaled(self, model):
        """K scaled by the main rotors' torque ratios at the modelled pitches, with the speeds and
        the motor decay the split needs (nominal pitch and no speeds without a model)."""
        if model is None:
            w_now, db, decay = None, (0.0, 0.0, 0.0), 0.0
        else:
            w_now, db, decay = model.speeds, model.dbeta, model.motor_decay
        h1, h3 = self.torque_ratios(db[0], db[2])
        K = self.K if h1 == 1.0 and h3 == 1.0 else torque_scaled_K(self.K, h1, h3)
        return K, w_now, decay

    def _allocate_vpp(self, v, model) -> AllocationResult:
        K, w_now, decay = self._pitch_scaled(model)
        U = _solve_small(K, np.ascontiguousarray(v, dtype=np.float64))
        saturated = not self.feasible(U)
        if saturated:
            U = self.wls(v, K)
            achieved = K.dot(U)
        else:
            achieved = np.array(v, dtype=float)
        return self.split(U, achieved, saturated, w_now, decay)

    def _allocate_failed(self, v, model) -> AllocationResult:
        """Around a stuck rotor speed or blade pitch (design.md §5.4), whatever the mode, and
        around a dead rotor or a stuck tilt in modes 1 and 2 (their held entries in the WLS even
        when the unconstrained solution is feasible): the
        pitch-scaled K at the modelled (measured) pitches, the WLS with any fixed entries, each
        healthy rotor split as in mode 2 (mode 1 keeps its governed speeds), then a stuck speed's
        rotor takes the pitch g_T⁻¹(Ω / ω_stuck²) and a stuck pitch's rotor the speed √(Ω / g_T(δβ_stuck))."""
        K, w_now, decay = self._pitch_scaled(model)
        U = np.linalg.solve(K, np.asarray(v, dtype=float))
        saturated = not self.feasible(U)
        if saturated or self.fixed or self.fixed_tilt:
            U = self.wls(v, K)
        achieved = K.dot(U)
        if not saturated:
            saturated = bool(np.any(np.abs(achieved - np.asarray(v, dtype=float)) > 1e-3 * (1.0 + np.abs(v))))
        mode = self.mode
        self.mode = mode if mode else 2
        try:
            res = self.split(U, achieved, saturated, w_now, decay)
        finally:
            self.mode = mode
        u = U.tolist()
        omega = [math.hypot(u[0], u[1]), u[4], math.hypot(u[2], u[3])]   # Ω per rotor (tail signed)
        w = [res.omega1, res.omega2, res.omega3]
        d = [res.dbeta1, res.dbeta2, res.dbeta3]
        blades = (self._blade_m, self._blade_t, self._blade_m)
        for r, ws in self.stuck_speed.items():
            w[r] = ws
            sq = ws * abs(ws) if r == 1 else ws * ws
            d[r] = blades[r].dbeta_for_thrust_ratio(omega[r] / sq if abs(sq) >= 1.0 else 1.0)
        for r, dbs in self.stuck_pitch.items():
            d[r] = dbs
            g = max(blades[r].ratios(dbs)[0], 0.05)
            w[r] = math.copysign(math.sqrt(abs(omega[r]) / g), omega[r]) if r == 1 else math.sqrt(
                omega[r] / g)
            w_max = self.omega2_max if r == 1 else self.omega_max   # a speed it can reach (§5.4)
            if abs(w[r]) > w_max:
                w[r] = math.copysign(w_max, w[r])
                saturated = True
        a1, a3 = res.alpha1, res.alpha3
        cmd = (w[0] / self.omega_max, w[1] / self.omega2_max, w[2] / self.omega_max, a1 / self.tilt_max,
               a3 / self.tilt_max, d[0] / self._bscale_m, d[1] / self._bscale_t, d[2] / self._bscale_m)
        return AllocationResult(U=U, omega1=w[0], omega2=w[1], omega3=w[2], alpha1=a1, alpha3=a3, cmd=cmd,
                                achieved=achieved, saturated=saturated, dbeta1=d[0], dbeta2=d[1], dbeta3=d[2])

    def split(self, U, achieved, saturated: bool, w_now=None, decay: float = 0.0) -> AllocationResult:
        """Each rotor's thrust-equivalent Ω_i of a feasible U between speed and pitch (modes 1, 2).

        ``w_now`` the actuator model's speeds (ω1, ω2, ω3) now and ``decay`` its e^(−dt/τ_m): the
        pitch is set against the speed predicted at the end of the step (None: the target speed)."""
        u1, u2, u3, u4, u5 = U.tolist() if isinstance(U, np.ndarray) else (float(x) for x in U)
        om1, om3 = math.hypot(u1, u2), math.hypot(u3, u4)
        a1, a3 = math.atan2(u2, u1), math.atan2(u4, u3)
        if self.mode == 1:
            w1 = w3 = self._w_gov
            w2 = self._w2_gov
        else:
            w1, w3 = math.sqrt(om1), math.sqrt(om3)
            w2 = max(math.sqrt(abs(u5)), self._w2_min)
        if w_now is None:
            p1, p2, p3 = w1, w2, w3
        else:
            p1 = w1 + (w_now[0] - w1) * decay
            p2 = w2 + (w_now[1] - w2) * decay
            p3 = w3 + (w_now[2] - w3) * decay
        bm, bt = self._blade_m, self._blade_t
        db1 = bm.dbeta_for_thrust_ratio(om1 / max(p1 * p1, 1.0))
        db3 = bm.dbeta_for_thrust_ratio(om3 / max(p3 * p3, 1.0))
        db2 = bt.dbeta_for_thrust_ratio(u5 / max(p2 * abs(p2), 1.0))
        cmd = (w1 / self.omega_max, w2 / self.omega2_max, w3 / self.omega_max, a1 / self.tilt_max,
               a3 / self.tilt_max, db1 / self._bscale_m, db2 / self._bscale_t, db3 / self._bscale_m)
        return AllocationResult(U=U, omega1=w1, omega2=w2, omega3=w3, alpha1=a1, alpha3=a3, cmd=cmd,
                                achieved=achieved, saturated=saturated, dbeta1=db1, dbeta2=db2, dbeta3=db3)

    def U_from_cmd(self, cmd) -> np.ndarray:
        """Inverse map: normalised channels (w1, tail, w3, a1, a3[, b1, b2, b3]) → U (thrust-equivalent:
        each rotor's ω² times its g_T at the commanded pitch)."""
        c = [float(x) for x in cmd]
        w1, s, w3, a1, a3 = c[:5]
        om1, om3 = w1 * self.omega_max, w3 * self.omega_max
        om2 = s * self.omega2_max
        U = self.af.U_from_actuators(om1, om2 * abs(om2), om3, a1 * self.tilt_max, a3 * self.tilt_max)
        if len(c) == 8 and (c[5] or c[6] or c[7]):
            g1 = self._blade_m.ratios(c[5] * self._bscale_m)[0]
            g2 = self._blade_t.ratios(c[6] * self._bscale_t)[0]
            g3 = self._blade_m.ratios(c[7] * self._bscale_m)[0]
            U = U * np.array([g1, g1, g3, g3, g2])
        return U


def trim_actuator_state(airframe: Airframe, v) -> ActuatorState:
    """The actuator state that makes the demand ``v`` = [L M N X Z] in the controller's model
    (K⁻¹ v, no limits). ``v = (0, 0, 0, 0, m g)`` is the model's level hover trim."""
    w1, a1, w3, a3, w2 = actuators_from_U(airframe.K_inv @ np.asarray(v, dtype=float))
    return ActuatorState(omega1=w1, omega2=w2, omega3=w3, alpha1=a1, alpha3=a3)
