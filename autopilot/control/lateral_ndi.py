"""Lateral (y) loop: NDI with a reference model and the sigma-pi network (paper §4.2.2;
design.md §4.4), and the INDI variant of design.md §4.7 (beyond the paper).

Model (paper Eq. 28-31), with the roll as the input u_y = sin φ::

    ÿ = f(ϑ) + g(ϑ) u_y,   f = (X cθ sψ + Z cφ sθ sψ)/m,   g = −Z cψ/m

Pseudo-control (Eq. 32)::

    v = v_rm + v_pd − v_ad,   v_rm = ÿ_rm,   v_pd = k_p (y_rm − y) + k_d (ẏ_rm − ẏ)

Inversion:

* ``law = 0`` NDI (paper): u_y = (v − f)/g; with ``use_side_force`` the modelled side force Y of
  the dihedral (design.md §3.3; the paper drops it) enters f as Y (sφ sθ sψ + cφ cψ)/m — it is
  what the vehicle trims with a small roll against (≈ 4e-4 rad in hover), otherwise a
  steady 4 mm lateral offset that the network's dead zone leaves in place;
* ``law = 1`` INDI: u_y = sin φ_f + (v − ÿ_f)/g, with ÿ_f the measured lateral inertial
  acceleration and sin φ_f the roll, both through the INDI low-pass (supplied by the caller).

Then φ_d = asin(clip(u_y, ±sin φ_max)) with φ_max ≤ 90° (default 45°).

Heading-frame option (beyond the paper; the controller's ``NI_POS_FRAME = 1``): the world x, y
pseudo-controls are rotated by −ψ into the heading frame, where ÿ_h = (Y cφ − Z sφ)/m is
inverted for φ (:meth:`LateralNdi.invert_heading`); the paper's g = −Z cψ/m vanishes at
ψ = ±90°, this one never does.

Reference model: ÿ_rm = ω_rm² (y_d − y_rm) − 2 ζ_rm ω_rm ẏ_rm, discretised exactly (zero-order
hold on y_d, matrix exponential computed once). ω_rm = 0 selects pass-through
(y_rm, ẏ_rm, ÿ_rm) = (y_d, ẏ_d, ÿ_d), right for the smooth trajectories of
:mod:`autopilot.navigation.trajectory`. g is kept away from zero (|g| ≥ ``_G_MIN``), since the vehicle
cannot push sideways through roll when Z cψ vanishes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg import expm

from autopilot.control.sigma_pi import SigmaPiNetwork

__all__ = ["LateralGains", "LateralOutput", "LateralNdi", "LAW_NDI", "LAW_INDI"]

LAW_NDI = 0
LAW_INDI = 1
_G_MIN = 0.5  # |g| floor [m/s² per unit sin φ] (5 % of hover)


@dataclass(frozen=True, slots=True)
class LateralGains:
    """Lateral loop settings.

    k_p, k_d : PD gains (paper Table 2 Y row) [1/s², 1/s].
    law : LAW_NDI (paper) or LAW_INDI.
    rm_omega : reference-model natural frequency [rad/s]; 0 = pass-through.
    rm_zeta : reference-model damping [-].
    phi_max : limit on |φ_d| [rad].
    use_side_force : include the modelled side force Y in f (NDI law).
    """

    k_p: float
    k_d: float
    law: int = LAW_NDI
    rm_omega: float = 0.0
    rm_zeta: float = 1.0
    phi_max: float = math.radians(45.0)
    use_side_force: bool = True


class LateralOutput(NamedTuple):
    """One lateral step (immutable typed tuple).

    φ_d [rad], u_y [-], v and v_ad [m/s²], ε = (e, ė) [m, m/s].
    """

    phi_d: float
    u_y: float
    v: float
    v_ad: float
    eps: tuple[float, float]


class LateralNdi:
    """The y loop with its reference model and network.

    Parameters
    ----------
    mass : float
        m [kg].
    gains : LateralGains
    network : SigmaPiNetwork
        Its P must be built from the same k_p, k_d.
    dt_s : float
        Step [s].
    """

    def __init__(self, mass: float, gains: LateralGains, network: SigmaPiNetwork, dt_s: float):
        if gains.law not in (LAW_NDI, LAW_INDI):
            raise ValueError(f"unknown lateral law {gains.law}")
        self.mass = float(mass)
        self.gains = gains
        self.network = network
        self.dt_s = float(dt_s)
        self._sin_max = math.sin(min(gains.phi_max, 0.5 * math.pi))
        w, z = gains.rm_omega, gains.rm_zeta
        if w > 0:
            M = np.zeros((3, 3))
            M[0, 1] = 1.0
            M[1, 0], M[1, 1], M[1, 2] = -w * w, -2 * z * w, w * w
            E = expm(M * self.dt_s)
            self._Ad = [[float(E[0, 0]), float(E[0, 1])], [float(E[1, 0]), float(E[1, 1])]]
            self._Bd = [float(E[0, 2]), float(E[1, 2])]
        self.reset(0.0, 0.0)

    def reset(self, y: float, vy: float) -> None:
        """Start the reference model at (y, ẏ) with no acceleration."""
        self.y_rm, self.vy_rm, self.ay_rm = float(y), float(vy), 0.0

    def _reference(self, y_d: float, vy_d: float, ay_d: float) -> None:
        w = self.gains.rm_omega
        if w <= 0:
            self.y_rm, self.vy_rm, self.ay_rm = y_d, vy_d, ay_d
            return
        A, B = self._Ad, self._Bd
        y, v = self.y_rm, self.vy_rm
        self.y_rm = A[0][0] * y + A[0][1] * v + B[0] * y_d
        self.vy_rm = A[1][0] * y + A[1][1] * v + B[1] * y_d
        self.ay_rm = w * w * (y_d - self.y_rm) - 2 * self.gains.rm_zeta * w * self.vy_rm

    def pseudo_control(self, y: float, vy: float, y_d: float, vy_d: float, ay_d: float,
                       forces, ref_pos, pos) -> tuple[float, float, float, float]:
        """Reference model, PD and network (Eq. 32): returns (v, v_ad, e, ė) [m/s², m/s², m, m/s].

        ``forces`` = (X, Y, Z) [N] feed the network's c2; the weights are updated here.
        """
        g_ = self.gains
        self._reference(y_d, vy_d, ay_d)
        e0, e1 = self.y_rm - y, self.vy_rm - vy
        v_ad = self.network.step(e0, e1, ref_pos, forces, pos, self.dt_s)  # output, then update
        v = self.ay_rm + g_.k_p * e0 + g_.k_d * e1 - v_ad  # Eq. 32
        return v, v_ad, e0, e1

    def _clip_roll(self, u_y: float) -> tuple[float, float]:
        u_y = max(-self._sin_max, min(self._sin_max, u_y))
        return math.asin(u_y), u_y

    def invert_world(self, v: float, euler, X: float, Y: float, Z: float, sin_phi_f: float,
                     ay_f: float) -> tuple[float, float]:
        """The paper's inversion for the world-y acceleration ``v``: returns (φ_d, u_y)."""
        phi, theta, psi = euler
        sp, cp = math.sin(psi), math.cos(psi)
        m = self.mass
        g = -Z * cp / m
        if abs(g) < _G_MIN:
            g = math.copysign(_G_MIN, g) if g != 0.0 else -_G_MIN
        if self.gains.law == LAW_NDI:
            cf, st = math.cos(phi), math.sin(theta)
            f = X * math.cos(theta) * sp + Z * cf * st * sp  # Eq. 29 (times m)
            if self.gains.use_side_force:
                f += Y * (math.sin(phi) * st * sp + cf * cp)
            return self._clip_roll((v - f / m) / g)
        return self._clip_roll(sin_phi_f + (v - ay_f) / g)

    def invert_heading(self, ay_h: float, phi: float, Y: float, Z: float, sin_phi_f: float,
                       ay_h_f: float) -> tuple[float, float]:
        """Inversion in the heading frame (x_h forward, y_h left, level): ÿ_h = (Y cφ − Z sφ)/m,
        g_h = −Z/m, defined at every heading. Returns (φ_d, u_y) for the desired ``ay_h``."""
        m = self.mass
        g = -Z / m
        if abs(g) < _G_MIN:
            g = math.copysign(_G_MIN, g) if g != 0.0 else -_G_MIN
        if self.gains.law == LAW_NDI:
            f = Y * math.cos(phi) / m if self.gains.use_side_force else 0.0
            return self._clip_roll((ay_h - f) / g)
        return self._clip_roll(sin_phi_f + (ay_h - ay_h_f) / g)

    def update(self, y: float, vy: float, y_d: float, vy_d: float, ay_d: float,
               euler, X: float, Y: float, Z: float, ref_pos, pos,
               sin_phi_f: float, ay_f: float) -> LateralOutput:
        """One step of the lateral law in the paper's (world-frame) form.

        Parameters
        ----------
        y, vy : lateral position [m] and velocity [m/s] (W).
        y_d, vy_d, ay_d : reference and its derivatives.
        euler : (φ, θ, ψ) [rad].
        X, Y, Z : body forces this step [N] (X, Z from the position loop; Y modelled).
        ref_pos, pos : (x_d, y_d, z_d) and (x, y, z) [m], the network inputs.
        sin_phi_f, ay_f : filtered sin φ and lateral inertial acceleration (INDI law only).
        """
        v, v_ad, e0, e1 = self.pseudo_control(y, vy, y_d, vy_d, ay_d, (X, Y, Z), ref_pos, pos)
        phi_d, u_y = self.invert_world(v, euler, X, Y, Z, sin_phi_f, ay_f)
        return LateralOutput(phi_d=phi_d, u_y=u_y, v=v, v_ad=v_ad, eps=(e0, e1))
