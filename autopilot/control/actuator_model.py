"""The autopilot's model of its actuators, driven by its own commands (design.md §3.1, §4.2).

INDI needs the moment the actuators make *now* (τ_0 of paper Eq. 20) and the forces
(û_0 of Eq. 27). Nothing measures them, so the autopilot runs this model of the actuators
on the commands it sent, and passes K U_model through the same low-pass filter as the gyro.

Dynamics (continuous time, the command c held over a step, as the plant holds it):

* rotors (both mains and the signed tail speed): ω̇ = (c − ω)/τ_m, τ_m = ``motor_tau``;
* tilt servos: α̇ = clip((c − α)/τ_s, −r, r), τ_s = ``servo_tau``, r = ``servo_rate_max``.

Both are advanced over one step in closed form (no sub-steps): the rotors by the exact
exponential ω ← c + (ω − c) e^(−dt/τ_m); the servo by a rate-limited segment of length
t1 = (|c − α| − r τ_s)/r (when the error starts beyond r τ_s) followed by the exact exponential.
"""

from __future__ import annotations

import math

import numpy as np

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
        self._set(0.0, 0.0, 0.0, 0.0, 0.0)

    def set_time_constants(self, motor_tau: float, servo_tau: float) -> None:
        """Use these time constants [s] from now on (identified ones, design.md §4.2)."""
        self.motor_tau = float(motor_tau)
        self.servo_tau = float(servo_tau)
        self._decay = math.exp(-self.dt_s / self.motor_tau)
        self._tau_s = self.servo_tau
        self._servo_decay = math.exp(-self.dt_s / self.servo_tau)

    def _set(self, w1: float, w2: float, w3: float, a1: float, a3: float) -> None:
        self._w1, self._w2, self._w3, self._a1, self._a3 = w1, w2, w3, a1, a3
        s1, s3 = w1 * w1, w3 * w3
        u1, u3 = s1 * math.cos(a1), s3 * math.cos(a3)
        self.U = np.array((u1, s1 * math.sin(a1), u3, s3 * math.sin(a3), w2 * abs(w2)))
        self.v = self._K.dot(self.U)  # [L M N X Z] in the controller's model (Eq. 6-8); .dot: as @, cheaper
        # Side force of the dihedral, not in K (design.md §3.3): Y = k_T sin γ (u3 − u1).
        self.Y = self._kY * (u3 - u1)

    @property
    def state(self) -> ActuatorState:
        """The modelled actuator state now."""
        return ActuatorState(omega1=self._w1, omega2=self._w2, omega3=self._w3, alpha1=self._a1,
                             alpha3=self._a3)

    def reset(self, state: ActuatorState) -> None:
        """Set the modelled actuators to ``state`` (a steady state, e.g. the hover trim)."""
        self._set(state.omega1, state.omega2, state.omega3, state.alpha1, state.alpha3)

    def step(self, omega1_cmd: float, omega2_cmd: float, omega3_cmd: float,
             alpha1_cmd: float, alpha3_cmd: float) -> np.ndarray:
        """Advance one step under the held commands [rad/s, rad]; returns [L M N X Z] (5,)."""
        d = self._decay
        w1 = omega1_cmd + (self._w1 - omega1_cmd) * d
        w2 = omega2_cmd + (self._w2 - omega2_cmd) * d
        w3 = omega3_cmd + (self._w3 - omega3_cmd) * d
        a1 = servo_step(self._a1, alpha1_cmd, self.dt_s, self._tau_s, self._rate, self._servo_decay)
        a3 = servo_step(self._a3, alpha3_cmd, self.dt_s, self._tau_s, self._rate, self._servo_decay)
        self._set(w1, w2, w3, a1, a3)
        return self.v
