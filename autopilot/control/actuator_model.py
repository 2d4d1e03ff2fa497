"""The autopilot's model of its actuators, driven by its own commands (design.md §3.1, §4.2).

INDI needs the moment the actuators make *now* (τ_0 of paper Eq. 20) and the forces
(û_0 of Eq. 27). Nothing measures them, so the autopilot runs this model of the actuators
on the commands it sent, and passes K U_model through the same low-pass filter as the gyro.

Dynamics (continuous time, the command c held over a step, as the plant holds it):

* rotors (both mains and the signed tail speed): ω̇ = (c − ω)/τ_m, τ_m = ``motor_tau``;
* tilt servos: α̇ = clip((c − α)/τ_s, −r, r), τ_s = ``servo_tau``, r = ``servo_rate_max``;
* pitch servos (design.md §3.8): the same law with ``pitch_tau`` and ``pitch_rate_max``, the
  offset δβ clipped to its range.

With blade pitch the model's U is thrust-equivalent, Ω_i = g_T(δβ_i) ω_i², and its moment uses
K with the reaction torques scaled by g_Q / g_T (:func:`autopilot.control.allocation.torque_scaled_K`,
design.md §4.8); at δβ = 0 both are the paper's, bit for bit.

Both are advanced over one step in closed form (no sub-steps): the rotors by the exact
exponential ω ← c + (ω − c) e^(−dt/τ_m); the servo by a rate-limited segment of length
t1 = (|c − α| − r τ_s)/r (when the error starts beyond r τ_s) followed by the exact exponential.
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.control.allocation import torque_scaled_K
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorState

__all__ = ["ActuatorModel", "servo_step"]


def servo_step(alpha: float, cmd: float, dt: float, tau: float, rate_max: float,
               decay: float | None = None) -> float:
    """Exact solution over ``dt`` of α̇ = clip((cmd − α)/τ, −r, r) [rad].

    ``decay`` may pass a precomputed e^(−dt/τ).
    """
    e = cmd - alpha
    band = rate_max * tau
    ae = abs(e)
    if ae > band:
        t1 = (ae - band) / rate_max
        if t1 >= dt:
            return alpha + math.copysign(rate_max * dt, e)
        return cmd - math.copysign(band, e) * math.exp(-(dt - t1) / tau)
    return cmd - e * (math.exp(-dt / tau) if decay is None else decay)


class ActuatorModel:
    """Modelled actuator state and the [L M N X Z] it makes.

    Parameters
    ----------
    airframe : Airframe
        Supplies K, the time constants and the servo rate limit.
    dt_s : float
        Step [s].
    """

    def __init__(self, airframe: Airframe, dt_s: float):
        self.af = airframe
        self.dt_s = float(dt_s)
        self._decay = math.exp(-self.dt_s / airframe.motor_tau)
        self._tau_s = airframe.servo_tau
        self._servo_decay = math.exp(-self.dt_s / airframe.servo_tau)
        self._rate = airframe.servo_rate_max
        self._K = airframe.K
        self._kY = airframe.k_T_main * math.sin(airframe.dihedral)
        self.motor_tau = airframe.motor_tau
        self.servo_tau = airframe.servo_tau
        self._bm, self._bt = airframe.blade_main, airframe.blade_tail
        self._p_tau, self._p_rate = airframe.pitch_tau, airframe.pitch_rate_max
        self._p_decay = math.exp(-self.dt_s / airframe.pitch_tau)
        bm, bt = self._bm, self._bt
        self._p_lo = (bm.pitch_min - bm.theta0, bt.pitch_min - bt.theta0, bm.pitch_min - bm.theta0)
        self._p_hi = (bm.pitch_max - bm.theta0, bt.pitch_max - bt.theta0, bm.pitch_max - bm.theta0)
        self._set(0.0, 0.0, 0.0, 0.0, 0.0)

    def set_time_constants(self, motor_tau: float, servo_tau: float) -> None:
        """Use these time constants [s] from now on (identified ones, design.md §4.2)."""
        self.motor_tau = float(motor_tau)
        self.servo_tau = float(servo_tau)
        self._decay = math.exp(-self.dt_s / self.motor_tau)
        self._tau_s = self.servo_tau
        self._servo_decay = math.exp(-self.dt_s / self.servo_tau)

    def _set(self, w1: float, w2: float, w3: float, a1: float, a3: float, b1: float = 0.0, b2: float = 0.0,
             b3: float = 0.0) -> None:
        self._w1, self._w2, self._w3, self._a1, self._a3 = w1, w2, w3, a1, a3
        self._b1, self._b2, self._b3 = b1, b2, b3
        s1, s3 = w1 * w1, w3 * w3
        s2 = w2 * abs(w2)
        K = self._K
        if b1 != 0.0 or b2 != 0.0 or b3 != 0.0:  # blade pitch off nominal (design.md §4.8)
            gt1, gq1 = self._bm.ratios(b1)
            gt2 = self._bt.ratios(b2)[0]
            gt3, gq3 = self._bm.ratios(b3)
            s1, s2, s3 = s1 * gt1, s2 * gt2, s3 * gt3
            K = torque_scaled_K(K, gq1 / max(gt1, 0.05), gq3 / max(gt3, 0.05))
        u1, u3 = s1 * math.cos(a1), s3 * math.cos(a3)
        self.U = np.array((u1, s1 * math.sin(a1), u3, s3 * math.sin(a3), s2))
        self.v = K.dot(self.U)  # [L M N X Z] in the controller's model (Eq. 6-8); .dot: as @, cheaper
        # Side force of the dihedral, not in K (design.md §3.3): Y = k_T sin γ (u3 − u1).
        self.Y = self._kY * (u3 - u1)

    @property
    def state(self) -> ActuatorState:
        """The modelled actuator state now."""
        return ActuatorState(omega1=self._w1, omega2=self._w2, omega3=self._w3, alpha1=self._a1,
                             alpha3=self._a3, dbeta1=self._b1, dbeta2=self._b2, dbeta3=self._b3)

    @property
    def speeds(self) -> tuple[float, float, float]:
        """Modelled rotor speeds (ω1, ω2, ω3) [rad/s] now."""
        return self._w1, self._w2, self._w3

    @property
    def dbeta(self) -> tuple[float, float, float]:
        """Modelled blade-pitch offsets (δβ1, δβ2, δβ3) [rad] now."""
        return self._b1, self._b2, self._b3

    @property
    def motor_decay(self) -> float:
        """e^(−dt/τ_m) of the model's motor time constant."""
        return self._decay

    def reset(self, state: ActuatorState) -> None:
        """Set the modelled actuators to ``state`` (a steady state, e.g. the hover trim)."""
        self._set(state.omega1, state.omega2, state.omega3, state.alpha1, state.alpha3, state.dbeta1,
                  state.dbeta2, state.dbeta3)

    def step(self, omega1_cmd: float, omega2_cmd: float, omega3_cmd: float,
             alpha1_cmd: float, alpha3_cmd: float, dbeta1_cmd: float = 0.0, dbeta2_cmd: float = 0.0,
             dbeta3_cmd: float = 0.0) -> np.ndarray:
        """Advance one step under the held commands [rad/s, rad]; returns [L M N X Z] (5,)."""
        d = self._decay
        w1 = omega1_cmd + (self._w1 - omega1_cmd) * d
        w2 = omega2_cmd + (self._w2 - omega2_cmd) * d
        w3 = omega3_cmd + (self._w3 - omega3_cmd) * d
        a1 = servo_step(self._a1, alpha1_cmd, self.dt_s, self._tau_s, self._rate, self._servo_decay)
        a3 = servo_step(self._a3, alpha3_cmd, self.dt_s, self._tau_s, self._rate, self._servo_decay)
        b1, b2, b3 = self._b1, self._b2, self._b3
        if b1 != 0.0 or b2 != 0.0 or b3 != 0.0 or dbeta1_cmd != 0.0 or dbeta2_cmd != 0.0 or dbeta3_cmd != 0.0:
            lo, hi, dt = self._p_lo, self._p_hi, self.dt_s
            tau, rate, dec = self._p_tau, self._p_rate, self._p_decay
            b1 = min(max(servo_step(b1, dbeta1_cmd, dt, tau, rate, dec), lo[0]), hi[0])
            b2 = min(max(servo_step(b2, dbeta2_cmd, dt, tau, rate, dec), lo[1]), hi[1])
            b3 = min(max(servo_step(b3, dbeta3_cmd, dt, tau, rate, dec), lo[2]), hi[2])
        self._set(w1, w2, w3, a1, a3, b1, b2, b3)
        return self.v
