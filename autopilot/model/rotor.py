"""Variable-pitch rotor: thrust and torque as functions of rotor speed and blade pitch (design.md §3.8).

Blade-element momentum theory in hover, untwisted blade, symmetric aerofoil (Leishman,
*Principles of Helicopter Aerodynamics* ch. 2-3; Cutler & How 2015 for the variable-pitch
quadrotor). Helicopter convention ``T = C_T ρ A (ωR)²``, ``Q = C_Q ρ A (ωR)² R``; the paper's
coefficients (``T = ½ C_T ρ A r² ω²``) are twice these, converted once in :meth:`BladeModel.calibrate`::

    C_T(θ) = (σ a / 2) (θ / 3 − λ / 2),   λ = sgn(θ) sqrt(|C_T| / 2)            (hover inflow)
    ⇒ λ(θ) = sgn(θ) (σ a / 16) (sqrt(1 + 64 |θ| / (3 σ a)) − 1),   C_T = sgn(θ) 2 λ²
    C_Q(θ) = C_T λ + σ C_d0 / 8                                               (induced + profile)
    stall: the blade's angle of attack at 3/4 radius, θ − λ / 0.75, reaches α_stall at θ_s;
           beyond ±θ_s the thrust and torque stay at their stall values (a plateau)

with solidity ``σ = N_b c / (π R)`` and lift slope ``a``. Calibration against paper Table 3:
θ0 is the pitch that gives the paper's C_T (closed form: θ = 3 (2 C_T / (σ a) + λ / 2)), and
C_d0 the profile drag that makes C_Q(θ0) the paper's C_To. A rotor's thrust and torque are
then the paper's constants scaled by ratios that are exactly 1 at the nominal pitch::

    T = k_T g_T(β) ω|ω|,   Q = k_To g_Q(β) ω²,   g_T = C_T(β) / C_T(β0),   g_Q = C_Q(β) / C_Q(β0)

Pitch is carried everywhere as the offset ``δβ = β − β0`` [rad] (0: the paper's blade), so
that the ratios are 1.0 *exactly* at δβ = 0 (:func:`pitch_ratios` returns the literal) and the
paper's configuration flies bit for bit as it did without blade pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from numba import njit

__all__ = ["BladeModel", "pitch_ratios", "pitch_ratios_py", "hover_inflow"]

#: The 3/4-radius station at which the blade's angle of attack is taken (stall).
R_STALL = 0.75


def hover_inflow(theta: float, sigma_a: float) -> float:
    """λ(θ) of the module docstring (signed like θ)."""
    at = abs(theta)
    lam = sigma_a / 16.0 * (math.sqrt(1.0 + 64.0 * at / (3.0 * sigma_a)) - 1.0)
    return math.copysign(lam, theta)


@njit(cache=True, fastmath=False)
def pitch_ratios(dbeta, theta0, sigma_a, ct0, cq0, profile, theta_stall):
    """``(g_T, g_Q)`` at the pitch offset ``dbeta`` [rad] (module docstring); (1, 1) at 0 exactly.

    ``theta0`` nominal pitch, ``sigma_a`` σ a, ``ct0`` and ``cq0`` C_T and C_Q at θ0, ``profile``
    σ C_d0 / 8, ``theta_stall`` θ_s [rad]. g_T is odd in θ (reverse thrust at negative pitch)."""
    if dbeta == 0.0:
        return 1.0, 1.0
    th = theta0 + dbeta
    at = min(abs(th), theta_stall)
    lam = sigma_a / 16.0 * (math.sqrt(1.0 + 64.0 * at / (3.0 * sigma_a)) - 1.0)
    ct = 2.0 * lam * lam
    cq = ct * lam + profile
    return math.copysign(ct, th) / ct0, cq / cq0


pitch_ratios_py = pitch_ratios.py_func


@dataclass(frozen=True)
class BladeModel:
    """One rotor's blade, calibrated to the paper's coefficients (module docstring).

    sigma : solidity [-].  lift_slope : a [1/rad].  theta0 : nominal pitch β0 [rad].
    cd0 : profile drag coefficient [-].  theta_stall : θ_s [rad].  ct0, cq0 : helicopter
    C_T and C_Q at θ0.  pitch_min, pitch_max : the pitch servo's range, physical β [rad].
    """

    sigma: float
    lift_slope: float
    theta0: float
    cd0: float
    theta_stall: float
    ct0: float
    cq0: float
    pitch_min: float
    pitch_max: float

    @classmethod
    def calibrate(cls, C_T_paper: float, C_To_paper: float, blades: float, chord: float, radius: float,
                  lift_slope: float, stall_aoa: float, pitch_min: float, pitch_max: float) -> BladeModel:
        """θ0 from the paper's C_T, C_d0 from its C_To; ValueError if no positive C_d0 does it."""
        sigma = blades * chord / (math.pi * radius)
        sa = sigma * lift_slope
        ct0 = 0.5 * C_T_paper
        cq0 = 0.5 * C_To_paper
        lam0 = math.sqrt(ct0 / 2.0)
        theta0 = 3.0 * (2.0 * ct0 / sa + 0.5 * lam0)
        profile = cq0 - ct0 * lam0
        if not profile > 0.0:
            raise ValueError(f"blade model: C_To {C_To_paper} is below the induced torque at C_T {C_T_paper} "
                             f"(no positive profile drag reproduces Table 3)")
        cd0 = 8.0 * profile / sigma
        # stall: θ − λ(θ)/0.75 = α_stall, increasing in θ (dλ/dθ < 0.75 for these rotors): bisection
        lo, hi = 0.0, stall_aoa + 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if mid - hover_inflow(mid, sa) / R_STALL < stall_aoa:
                lo = mid
            else:
                hi = mid
        return cls(sigma, lift_slope, theta0, cd0, lo, ct0, cq0, pitch_min, pitch_max)

    @cached_property
    def sigma_a(self) -> float:
        return self.sigma * self.lift_slope

    @cached_property
    def profile(self) -> float:
        """σ C_d0 / 8 (the torque coefficient at zero thrust)."""
        return self.sigma * self.cd0 / 8.0

    @cached_property
    def dbeta_min(self) -> float:
        """Lowest usable pitch offset [rad]: the servo's range, cut at stall."""
        return max(self.pitch_min, -self.theta_stall) - self.theta0

    @cached_property
    def dbeta_max(self) -> float:
        """Highest usable pitch offset [rad]: the servo's range, cut at stall."""
        return min(self.pitch_max, self.theta_stall) - self.theta0

    @cached_property
    def dbeta_scale(self) -> float:
        """The pitch channel's full scale [rad]: δβ = b · scale, b in [-1, 1] (design.md §6.1)."""
        return max(self.pitch_max - self.theta0, self.theta0 - self.pitch_min)

    def ct(self, theta: float) -> float:
        """Helicopter C_T at pitch θ [rad] (stall plateau beyond ±θ_s)."""
        lam = hover_inflow(max(-self.theta_stall, min(self.theta_stall, theta)), self.sigma_a)
        return math.copysign(2.0 * lam * lam, theta)

    def cq(self, theta: float) -> float:
        """Helicopter C_Q at pitch θ [rad]."""
        lam = hover_inflow(max(-self.theta_stall, min(self.theta_stall, theta)), self.sigma_a)
        return 2.0 * lam * lam * abs(lam) + self.profile

    def ratios(self, dbeta: float) -> tuple[float, float]:
        """``(g_T, g_Q)`` at the offset ``dbeta`` (the kernel's :func:`pitch_ratios`)."""
        return pitch_ratios_py(dbeta, *self._args)

    @cached_property
    def _args(self) -> tuple[float, ...]:
        return (self.theta0, self.sigma_a, self.ct0, self.cq0, self.profile, self.theta_stall)

    def dbeta_for_thrust_ratio(self, g: float) -> float:
        """The pitch offset whose g_T is ``g`` (closed form, signed; clipped to the usable range)."""
        ct = abs(g) * self.ct0
        lam = math.sqrt(0.5 * ct)
        theta = math.copysign(3.0 * (2.0 * ct / self.sigma_a + 0.5 * lam), g)
        d = theta - self.theta0
        lo, hi = self.dbeta_min, self.dbeta_max
        return lo if d < lo else hi if d > hi else d

    @cached_property
    def g_max(self) -> float:
        """Largest thrust ratio in the usable range."""
        return self.ratios(self.dbeta_max)[0]

    @cached_property
    def g_min(self) -> float:
        """Smallest (most negative) thrust ratio in the usable range."""
        return self.ratios(self.dbeta_min)[0]
