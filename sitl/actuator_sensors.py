"""What the ESCs and the tilt servos report: the plant's actuator telemetry (design.md §3.6, §6.1).

Real ESCs report the rotor speed they measure (BLHeli/DShot telemetry, the ESC_STATUS rpm of
MAVLink) and smart servos their shaft angle; sensor-based INDI uses them instead of a model of
the actuators (Smeur, Chu & de Croon 2016; Tal & Karaman 2021 fly INDI on rotor-speed
feedback). Every link step the plant samples its actuator state at the step's time::

    ω_i,meas = ω_i + σ_esc n            (rad/s; σ_esc = ``esc_noise`` rpm · 2π/60)
    α_j,meas = q round((α_j + σ_servo n) / q)      (rad; q = ``servo_quant``, 0: not quantised)
    δβ_i,meas = q round((δβ_i + σ_servo n) / q)    (the pitch servos, the same model)

The ESC_STATUS wire itself carries whole rpm (0.105 rad/s, 2e-5 of the hover speed). Both
noises default to zero; ``sensors.noiseless`` turns them off. The noise has its own child of
the plant seed (``SeedSequence(seed, spawn_key=(2,))``, the third child beside the wind's and
the sensor suite's), so turning it on changes no other random stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.model.airframe import ConfigError
from autopilot.model.datatypes import ActuatorSample, ActuatorState
from sitl.config import section_to_kwargs

__all__ = ["ActuatorSensorParams", "ActuatorSensors", "RPM_PER_RAD_S"]

#: rpm per rad/s (60 / 2π).
RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)


@dataclass(frozen=True)
class ActuatorSensorParams:
    """The ``actuator_sensors`` section of params/sim.yaml (absent: the defaults).

    enabled : send the actuator telemetry (ESC_STATUS, ACTUATOR_OUTPUT_STATUS) every step.
    esc_noise : rotor-speed white noise per sample, 1 sigma [rpm].
    servo_noise : tilt-angle white noise per sample, 1 sigma [rad].
    servo_quant : tilt-angle resolution [rad] (0: none).
    """

    enabled: bool = True
    esc_noise: float = 0.0
    servo_noise: float = 0.0
    servo_quant: float = 0.0

    @classmethod
    def from_section(cls, section: dict) -> ActuatorSensorParams:
        """Build from ``load_sim_config().get('actuator_sensors', {})``; bad keys raise ConfigError."""
        p = cls(**section_to_kwargs(section, cls, "actuator_sensors"))
        for name in ("esc_noise", "servo_noise", "servo_quant"):
            v = getattr(p, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0.0 or not math.isfinite(v):
                raise ConfigError(f"sim config [actuator_sensors]: {name} must be a finite number >= 0, "
                                  f"got {v!r}")
        return p


class ActuatorSensors:
    """Samples the actuator state (module docstring).

    Parameters
    ----------
    params : ActuatorSensorParams
    seed : int or SeedSequence (the plant's seed; its child ``spawn_key=(2,)`` is used).
    noiseless : True turns both noises and the quantisation off.
    """

    def __init__(self, params: ActuatorSensorParams, seed, noiseless: bool = False):
        self.params = params
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self._rng = np.random.default_rng(np.random.SeedSequence(ss.entropy, spawn_key=(*ss.spawn_key, 2)))
        self._esc_sigma = 0.0 if noiseless else params.esc_noise / RPM_PER_RAD_S
        self._servo_sigma = 0.0 if noiseless else params.servo_noise
        self._quant = 0.0 if noiseless else params.servo_quant

    def measure(self, time_us: int, state: ActuatorState) -> ActuatorSample | None:
        """The sample at ``time_us`` of the true ``state`` (None when disabled)."""
        if not self.params.enabled:
            return None
        w1, w2, w3, a1, a3 = state.omega1, state.omega2, state.omega3, state.alpha1, state.alpha3
        b1, b2, b3 = state.dbeta1, state.dbeta2, state.dbeta3
        se, ss, q = self._esc_sigma, self._servo_sigma, self._quant
        if se > 0.0:
            n = self._rng.standard_normal(3).tolist()
            w1, w2, w3 = w1 + se * n[0], w2 + se * n[1], w3 + se * n[2]
        if ss > 0.0:
            n = self._rng.standard_normal(2).tolist()
            a1, a3 = a1 + ss * n[0], a3 + ss * n[1]
        if q > 0.0:
            a1, a3 = q * round(a1 / q), q * round(a3 / q)
        if ss > 0.0:  # the pitch servos: the same noise and resolution, drawn after the tilts'
            n = self._rng.standard_normal(3).tolist()
            b1, b2, b3 = b1 + ss * n[0], b2 + ss * n[1], b3 + ss * n[2]
        if q > 0.0:
            b1, b2, b3 = q * round(b1 / q), q * round(b2 / q), q * round(b3 / q)
        return ActuatorSample(time_us, ActuatorState(w1, w2, w3, a1, a3, b1, b2, b3))
