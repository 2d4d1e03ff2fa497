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

_TOL = 1e-9  # relative tolerance of the feasibility test (rounding of the projection)

__all__ = ["AllocationLimits", "AllocationResult", "Allocator", "actuators_from_U", "bvls_active_set",
           "trim_actuator_state"]


@dataclass(frozen=True, slots=True)
class AllocationLimits:
    """Allocation tunables.

    omega_min_frac : minimum main-rotor speed as a fraction of omega_main_max [-].
    w_att : weight of the moment rows relative to the force rows in the WLS problem [-].
    tail_reversible : False forbids negative tail thrust (u5 ≥ 0).
    """

    omega_min_frac: float = 0.1
    w_att: float = 1.0e4
    tail_reversible: bool = True


class AllocationResult(NamedTuple):
    """One allocation (an immutable typed tuple: cheaper to build than a frozen dataclass).

    U : (5,) the allocated U (feasible).
    omega1, omega3 : main rotor speeds [rad/s]; omega2 : signed tail speed [rad/s].
    alpha1, alpha3 : tilts [rad].
    cmd : (w1, tail, w3, a1, a3), the normalised channels of design.md §6.1.
    achieved : (5,) K U, the [L M N X Z] the allocation actually makes.
    saturated : True when a limit bit (the WLS path was taken).
    """

    U: np.ndarray
    omega1: float
    omega2: float
    omega3: float
    alpha1: float
    alpha3: float
    cmd: tuple[float, float, float, float, float]
    achieved: np.ndarray
    saturated: bool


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
        s_tilt = min(1.0, math.sin(self.tilt_max))
        tail_lo = -1.0 if self.tail_reversible else 0.0
        c_min = self.r_min / self.r_main
        self._lb = np.array([c_min, -s_tilt, c_min, -s_tilt, tail_lo])
        self._ub = np.array([1.0, s_tilt, 1.0, s_tilt, 1.0])
        #: U entries held at a failed actuator's measured state (index -> value, U units; design.md
        #: §5.4): the WLS problem then allocates the others around it. Empty: the nominal allocation.
        self.fixed: dict[int, float] = {}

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
    def _box_lsq(self, b: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
        if self.solver == "scipy":
            return lsq_linear(self._A, b, bounds=(lb, ub), method="bvls").x
        x0 = np.clip(self._A_inv @ b, lb, ub)
        return bvls_active_set(self._AtA, self._A.T @ b, lb, ub, x0)

    def wls(self, v) -> np.ndarray:
        """Bounded weighted least squares (attitude rows weighted w_att); a feasible U."""
        b = self._wv * np.asarray(v, dtype=float)
        lb, ub = self._lb.copy(), self._ub.copy()
        for i, val in self.fixed.items():
            lb[i] = ub[i] = val / self._S[i]
        x = self._box_lsq(b, lb, ub)
        refine = False
        for i in (0, 2):  # shrink a rotor's box to the rectangle inscribed in its disk
            r = math.hypot(x[i], x[i + 1])
            if r > 1.0 + 1e-12:
                ca, sa = x[i] / r, max(abs(x[i + 1]) / r, _TOL)
                ub[i] = max(lb[i] + _TOL, ca)
                lb[i + 1], ub[i + 1] = -sa, sa
                refine = True
        if refine:
            x = self._box_lsq(b, lb, ub)
        U = self.project(x * self._S)
        for i, val in self.fixed.items():
            U[i] = val
        return U

    def allocate(self, v) -> AllocationResult:
        """Allocate the demand ``v`` = [L M N X Z] (N·m, N); see the module docstring."""
        U = self.K_inv.dot(v)  # Eq. 9 (ndarray.dot: bit-identical to @ here, half its call cost)
        if self.fixed:  # around a failed actuator (design.md §5.4): saturated when the demand is not met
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
               a1 / self.tilt_max, a3 / self.tilt_max)
        return AllocationResult(U=U, omega1=w1, omega2=w2, omega3=w3, alpha1=a1, alpha3=a3, cmd=cmd,
                                achieved=achieved, saturated=saturated)

    def U_from_cmd(self, cmd) -> np.ndarray:
        """Inverse map: normalised channels (w1, tail, w3, a1, a3) → U."""
        w1, s, w3, a1, a3 = (float(c) for c in cmd)
        om1, om3 = w1 * self.omega_max, w3 * self.omega_max
        om2 = s * self.omega2_max
        return self.af.U_from_actuators(om1, om2 * abs(om2), om3, a1 * self.tilt_max, a3 * self.tilt_max)


def trim_actuator_state(airframe: Airframe, v) -> ActuatorState:
    """The actuator state that makes the demand ``v`` = [L M N X Z] in the controller's model
    (K⁻¹ v, no limits). ``v = (0, 0, 0, 0, m g)`` is the model's level hover trim."""
    w1, a1, w3, a3, w2 = actuators_from_U(airframe.K_inv @ np.asarray(v, dtype=float))
    return ActuatorState(omega1=w1, omega2=w2, omega3=w3, alpha1=a1, alpha3=a3)
