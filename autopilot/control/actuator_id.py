"""Online identification of the actuator time constants from the ESC and servo telemetry
(design.md §4.2, "Actuator feedback").

INDI with the modelled actuator state (paper Eq. 20, 27; Smeur, Chu & de Croon 2016) is only
as good as the model's time constants: a motor three times slower than modelled makes the
modelled moment τ_0 lead the real one and the attitude loop diverges (design.md §4.2). When the
plant reports its rotor speeds and tilts, the first-order lag of each is identified from
consecutive samples under the held command c (the exact discrete model of the plant's
actuators, design.md §3.1)::

    ω_{k+1} − c_k = a (ω_k − c_k),   a = e^(−dt/τ)

by exponentially forgotten instrumental-variable least squares over the three rotors (one
``motor_tau``) and over the two servos (one ``servo_tau``; only steps where the servo stayed off
its rate limit). The regressor x_k = ω_k − c_k carries the measurement noise of ω_k, which
would bias plain least squares towards â = 0 (errors in variables: with 0.002 rad of servo
noise τ̂_s came out 0.017 s for 0.04); the instrument z_k = ω_{k−1} − c_k (the sample before,
whose noise is independent of ω_k's and ω_{k+1}'s) removes that bias::

    S_zy ← λ S_zy + Σ z_k (ω_{k+1} − c_k),   S_zx ← λ S_zx + Σ z_k x_k,
    â = S_zy / S_zx,   τ̂ = −dt / ln â          (once S_zx ≥ the excitation threshold, 0 < â < 1)

λ = 1 − dt/T_f with the forgetting horizon T_f. On noiseless samples of a first-order lag both
estimators are exact.
"""

from __future__ import annotations

import math

__all__ = ["ActuatorIdentifier"]

#: Forgetting horizon T_f [s].
FORGET_S = 5.0
#: Excitation threshold on S_zx: rotors [(rad/s)²], servos [rad²].
MIN_SXX_ROTOR = 1.0e4
MIN_SXX_SERVO = 1.0e-3


class ActuatorIdentifier:
    """Instrumental-variable estimate of the motor and servo time constants (module docstring).

    Parameters
    ----------
    dt_s : float
        Step [s].
    servo_rate_max : float
        The servos' rate limit [rad/s]: a step that moved a servo faster than 0.9 of it is
        not used (the lag is then the rate limit's, not the first-order one).
    """

    def __init__(self, dt_s: float, servo_rate_max: float):
        self.dt_s = float(dt_s)
        self._lam = 1.0 - self.dt_s / FORGET_S
        self._dmax = 0.9 * servo_rate_max * self.dt_s
        self.reset()

    def reset(self) -> None:
        """Forget every sample."""
        self._m_xy = self._m_xx = self._s_xy = self._s_xx = 0.0
        self._prev = self._prev2 = None

    def break_chain(self) -> None:
        """The next sample starts a new chain (a controller reset: the held command is unknown)."""
        self._prev = self._prev2 = None

    def update(self, cmd, meas) -> None:
        """One step: ``cmd`` the physical targets (ω1, ω2, ω3, α1, α3) held since the previous
        measurement, ``meas`` the measured state now (same order); None breaks the chain."""
        prev2, prev = self._prev2, self._prev
        self._prev2, self._prev = prev, meas
        if prev2 is None or prev is None or meas is None or cmd is None:
            if meas is None or cmd is None:
                self._prev2 = self._prev = None
            return
        lam = self._lam
        zy = zx = 0.0
        for i in (0, 1, 2):
            c = cmd[i]
            z, x, y = prev2[i] - c, prev[i] - c, meas[i] - c
            zy += z * y
            zx += z * x
        self._m_xy = lam * self._m_xy + zy
        self._m_xx = lam * self._m_xx + zx
        zy = zx = 0.0
        for i in (3, 4):
            if abs(meas[i] - prev[i]) < self._dmax:
                c = cmd[i]
                z, x, y = prev2[i] - c, prev[i] - c, meas[i] - c
                zy += z * y
                zx += z * x
        self._s_xy = lam * self._s_xy + zy
        self._s_xx = lam * self._s_xx + zx

    def _tau(self, xy: float, xx: float, min_xx: float) -> float | None:
        if not xx >= min_xx:
            return None
        a = xy / xx
        if not 0.0 < a < 1.0:
            return None
        return -self.dt_s / math.log(a)

    @property
    def motor_tau(self) -> float | None:
        """τ̂_m [s], or None while the rotors have not been excited enough."""
        return self._tau(self._m_xy, self._m_xx, MIN_SXX_ROTOR)

    @property
    def servo_tau(self) -> float | None:
        """τ̂_s [s], or None while the servos have not been excited enough."""
        return self._tau(self._s_xy, self._s_xx, MIN_SXX_SERVO)
