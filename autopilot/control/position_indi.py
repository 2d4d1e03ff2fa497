"""Position INDI for x and z (paper §4.2.1, Eq. 22-27; design.md §4.3).

PID with feed-forward on x̂ = (x, z) (parallel form, paper Table 2)::

    x̂̈_des = x̂̈_d + K_D (x̂̇_d − x̂̇) + K_P (x̂_d − x̂) + K_I ∫ (x̂_d − x̂)

Anti-windup: each integrator term K_I ∫e is clamped to ±``i_limit`` [m/s²], and the
integrators stop while the allocator reports saturation (conditional integration).

Incremental inversion with the body forces û = (X, Z)::

    G = (1/m) [[cθcψ, sφsψ + cφsθcψ], [−sθ, cφcθ]]                    (Eq. 25)
    û = û_0 + G⁻¹ (x̂̈_des − x̂̈_0)                                        (Eq. 27)

x̂̈_0 is the measured inertial acceleration (bias-corrected accelerometer low-passed in B,
rotated to W, plus gravity) and û_0 the modelled (X, Z) through the same filter.

The singularity: det G = (cφcψ + sφsθsψ)/m² vanishes near ψ = ±90° (the x axis of the
world is then reached only through the lateral loop). G⁻¹ = adj(G)/det is replaced by the
damped inverse adj(G) det/(det² + λ²) with λ = ``g_damp``/m²: identical to G⁻¹ to 1 part in
(det m²/g_damp)² away from the singularity (1e-4 at |cψ| = 0.5 with g_damp = 0.005),
bounded gain 1/(2λ) at it.

Heading-frame option (beyond the paper, :meth:`PositionIndi.forces_heading`): with the
desired and measured accelerations rotated by −ψ into the heading frame (x_h forward, level),
ẍ_h = (X cθ + Z cφ sθ)/m and z̈ = (−X sθ + Z cφ cθ)/m − g, so

    G_h = (1/m) [[cθ, cφ sθ], [−sθ, cφ cθ]],   det G_h = cφ/m²

which is regular at every heading (singular only at φ = ±90°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PositionGains", "PositionIndi"]


@dataclass(frozen=True, slots=True)
class PositionGains:
    """x and z PID gains (paper Table 2) and limits.

    kp_x, ki_x, kd_x, kp_z, ki_z, kd_z : PID gains [1/s², 1/s³, 1/s].
    i_limit : clamp on each integrator term K_I ∫e [m/s²].
    g_damp : damping λ m² of the G inverse [-].
    """

    kp_x: float
    ki_x: float
    kd_x: float
    kp_z: float
    ki_z: float
    kd_z: float
    i_limit: float
    g_damp: float


class PositionIndi:
    """The x, z loop with its integrator state.

    Parameters
    ----------
    mass : float
        m [kg].
    gains : PositionGains
    dt_s : float
        Step [s] for the integrators.
    """

    def __init__(self, mass: float, gains: PositionGains, dt_s: float):
        self.mass = float(mass)
        self.gains = gains
        self.dt_s = float(dt_s)
        self._lam = gains.g_damp / (self.mass * self.mass)
        self.reset()

    def reset(self) -> None:
        """Zero the integrators."""
        self.i_x = 0.0  # K_I ∫ e_x [m/s²]
        self.i_z = 0.0

    def accel_des(self, x: float, z: float, vx: float, vz: float, xd: float, zd: float,
                  vxd: float, vzd: float, axd: float, azd: float, integrate: bool) -> tuple[float, float]:
        """x̂̈_des [m/s²] (Eq. 22-23); integrates unless ``integrate`` is False."""
        g = self.gains
        ex, ez = xd - x, zd - z
        if integrate:
            lim = g.i_limit
            self.i_x = max(-lim, min(lim, self.i_x + g.ki_x * ex * self.dt_s))
            self.i_z = max(-lim, min(lim, self.i_z + g.ki_z * ez * self.dt_s))
        ax = axd + g.kd_x * (vxd - vx) + g.kp_x * ex + self.i_x
        az = azd + g.kd_z * (vzd - vz) + g.kp_z * ez + self.i_z
        return ax, az

    def g_matrix(self, phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
        """G of Eq. 25 as (g11, g12, g21, g22) [1/kg]."""
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        sp, cp = math.sin(psi), math.cos(psi)
        m = self.mass
        return ct * cp / m, (sf * sp + cf * st * cp) / m, -st / m, cf * ct / m

    def forces(self, accel_des, accel_0, u_0, phi: float, theta: float, psi: float) -> tuple[float, float]:
        """û = û_0 + G⁻¹ (x̂̈_des − x̂̈_0) [N] (Eq. 27), with the damped inverse."""
        g11, g12, g21, g22 = self.g_matrix(phi, theta, psi)
        det = g11 * g22 - g12 * g21
        k = det / (det * det + self._lam * self._lam)
        dax, daz = accel_des[0] - accel_0[0], accel_des[1] - accel_0[1]
        return (u_0[0] + k * (g22 * dax - g12 * daz),
                u_0[1] + k * (-g21 * dax + g11 * daz))

    def forces_heading(self, accel_des_h, accel_0_h, u_0, phi: float, theta: float) -> tuple[float, float]:
        """û = û_0 + G_h⁻¹ (x̂̈_des − x̂̈_0) in the heading frame (x_h, z) [N] (module docstring)."""
        cf = math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        m = self.mass
        g11, g12, g21, g22 = ct / m, cf * st / m, -st / m, cf * ct / m
        det = g11 * g22 - g12 * g21
        k = det / (det * det + self._lam * self._lam)
        dax, daz = accel_des_h[0] - accel_0_h[0], accel_des_h[1] - accel_0_h[1]
        return (u_0[0] + k * (g22 * dax - g12 * daz),
                u_0[1] + k * (-g21 * dax + g11 * daz))
