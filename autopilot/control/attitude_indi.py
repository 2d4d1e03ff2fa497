"""Attitude INDI (paper §4.1, Eq. 14-21; design.md §4.2).

Outer law: the cascade reading of paper Table 2 (angle P → rate setpoint, rate D → angular
acceleration) with feed-forward, on the ZYX Euler angles ϑ = (φ, θ, ψ)::

    ϑ̇ = J(ϑ) Ω                                                      (paper Eq. 2)
    ϑ̈_des = ϑ̈_d + K_D (ϑ̇_d + K_P (ϑ_d − ϑ) − ϑ̇)                     (ψ error wrapped to (−π, π])

Euler to body: from ϑ̇ = J Ω, Ω̇ = J⁻¹ ϑ̈ + (d/dt J⁻¹) ϑ̇ (equivalently J⁻¹(ϑ̈ − J̇ Ω)); the
J̇ term is *kept* here (it is a few products in closed form), not neglected. J(ϑ) contains
tan θ and 1/cos θ, so the law is singular at θ = ±90°; the controller caps θ_d below that
(``NI_THETA_MAX``) and this module clamps cos θ away from zero.

Incremental law (paper Eq. 20)::

    τ_cmd = τ_0 + I (Ω̇_des − Ω̇_0)

Ω̇_0 is the derivative of the low-passed, bias-corrected gyro; τ_0 the modelled actuator
moment through the *same* filter (the controller supplies both). The full inertia tensor
(with I_xz) is used; the gyroscopic term Ω × IΩ and every unmodelled moment are in the
measured Ω̇_0, so INDI absorbs them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.model.frames import wrap_pi_pos

__all__ = ["AttitudeGains", "AttitudeIndi"]

_COS_MIN = 1e-3  # |cos θ| floor in J(ϑ) (θ within 0.06° of ±90°)


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """Cascade gains of paper Table 2 (φ, θ, ψ).

    kp : angle error → rate setpoint [1/s]; kd : rate error → angular acceleration [1/s].
    """

    kp: tuple[float, float, float]
    kd: tuple[float, float, float]


class AttitudeIndi:
    """The attitude loop: Euler-angle cascade PD and the incremental moment law.

    Parameters
    ----------
    inertia : ndarray, shape (3, 3)
        I [kg·m²] (design.md §3.4).
    gains : AttitudeGains
    """

    def __init__(self, inertia: np.ndarray, gains: AttitudeGains):
        self.inertia = np.array(inertia, dtype=float)
        self._I = [[float(v) for v in row] for row in self.inertia]
        self.gains = gains

    def angular_accel_des(self, euler, omega_B, euler_d, euler_dot_d, euler_ddot_d
                          ) -> tuple[float, float, float]:
        """Ω̇_des [rad/s²] (body) from the attitude and its reference.

        Parameters
        ----------
        euler : (φ, θ, ψ) [rad]; omega_B : body rates Ω (3,) [rad/s];
        euler_d, euler_dot_d, euler_ddot_d : ϑ_d [rad], ϑ̇_d [rad/s], ϑ̈_d [rad/s²].
        """
        phi, theta, psi = euler
        p, q, r = float(omega_B[0]), float(omega_B[1]), float(omega_B[2])
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(theta), math.cos(theta)
        if abs(ct) < _COS_MIN:
            ct = math.copysign(_COS_MIN, ct)
        tt = st / ct
        # ϑ̇ = J(ϑ) Ω (Eq. 2)
        phid = p + sf * tt * q + cf * tt * r
        thed = cf * q - sf * r
        psid = (sf * q + cf * r) / ct
        kp, kd = self.gains.kp, self.gains.kd
        e = (euler_d[0] - phi, euler_d[1] - theta, wrap_pi_pos(euler_d[2] - psi))
        acc = (euler_ddot_d[0] + kd[0] * (euler_dot_d[0] + kp[0] * e[0] - phid),
               euler_ddot_d[1] + kd[1] * (euler_dot_d[1] + kp[1] * e[1] - thed),
               euler_ddot_d[2] + kd[2] * (euler_dot_d[2] + kp[2] * e[2] - psid))
        # Ω̇ = J⁻¹ ϑ̈ + (dJ⁻¹/dt) ϑ̇,  J⁻¹ = [[1, 0, −sθ], [0, cφ, sφcθ], [0, −sφ, cφcθ]]
        w0 = acc[0] - st * acc[2] - ct * thed * psid
        w1 = (cf * acc[1] + sf * ct * acc[2]
              - sf * phid * thed + (cf * ct * phid - sf * st * thed) * psid)
        w2 = (-sf * acc[1] + cf * ct * acc[2]
              - cf * phid * thed - (sf * ct * phid + cf * st * thed) * psid)
        return w0, w1, w2

    def moment(self, omega_dot_des, omega_dot_0, tau_0) -> tuple[float, float, float]:
        """τ_cmd = τ_0 + I (Ω̇_des − Ω̇_0) [N·m] (Eq. 20)."""
        d0 = omega_dot_des[0] - omega_dot_0[0]
        d1 = omega_dot_des[1] - omega_dot_0[1]
        d2 = omega_dot_des[2] - omega_dot_0[2]
        I0, I1, I2 = self._I
        return (tau_0[0] + I0[0] * d0 + I0[1] * d1 + I0[2] * d2,
                tau_0[1] + I1[0] * d0 + I1[1] * d1 + I1[2] * d2,
                tau_0[2] + I2[0] * d0 + I2[1] * d1 + I2[2] * d2)
