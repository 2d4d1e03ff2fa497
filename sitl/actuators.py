"""Actuator models: first-order motors and rate-limited first-order tilt servos (design.md §3.1-3.2).

Actuator state vector (everywhere in ``sitl``): ``(ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)`` —
rotor speeds [rad/s] (the tail signed: its sign is the sign of the command s), tilts [rad] and
blade-pitch offsets from the nominal pitch, δβ_i = β_i − β0_i [rad] (design.md §3.8).

Command mapping (the HIL_ACTUATOR_CONTROLS channel map of design.md §6.1, via
:class:`autopilot.model.datatypes.ActuatorCommand`)::

    ω1* = w1 ω_max,   ω3* = w3 ω_max          w1, w3 clipped to [0, 1]
    ω2* = s ω2_max                              s clipped to [-1, 1]   (T2 = k_T2 ω2|ω2|)
    α1* = a1 α_max,   α3* = a3 α_max           a1, a3 clipped to [-1, 1]
    δβi* = clip(bi Δβ_i, δβ_min,i, δβ_max,i)   bi clipped to [-1, 1]; Δβ_i the channel's full
                                               scale max(β_max − β0, β0 − β_min) (design.md §3.8)

Not armed: the rotor targets are 0 (the rotors spin down with the motor time constant); the
tilt and pitch servos keep following their commands. Non-finite channels (NaN, ±inf) are
rejected: a rotor channel counts as 0 (spin down, the safe side), a tilt or pitch channel holds
the present angle.

Discretisation over one physics step h (exact for the first-order lag; the servo's rate
limit clips the exact step)::

    ω_{k+1} = ω* + (ω_k − ω*) e^{−h/τ_m}
    α_{k+1} = α_k + clip((α* − α_k)(1 − e^{−h/τ_s}), ±ω̇_s,max h)
    δβ_{k+1} = clip(δβ_k + clip((δβ* − δβ_k)(1 − e^{−h/τ_p}), ±β̇_max h), δβ_min, δβ_max)

The fused kernel in :mod:`sitl.dynamics` applies exactly these updates inside its substep
loop (and evaluates them at h/2 for the RK4 midpoint stages); :func:`actuator_step` is the
readable reference the tests compare it with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorCommand, ActuatorState

__all__ = ["ActuatorParams", "command_targets", "actuator_step", "state_to_array", "array_to_state"]


@dataclass(frozen=True)
class ActuatorParams:
    """Limits and time constants, from the airframe (params/navig8.yaml)."""

    omega_main_max: float  # rad/s
    omega_tail_max: float  # rad/s
    tilt_max: float  # rad
    motor_tau: float  # s
    servo_tau: float  # s
    servo_rate_max: float  # rad/s
    pitch_tau: float = 0.015  # s
    pitch_rate_max: float = 8.0  # rad/s
    #: per rotor (1, 2, 3): the pitch offsets' range [rad] and the channels' full scale [rad]
    dbeta_lo: tuple[float, float, float] = (-0.2, -0.2, -0.2)
    dbeta_hi: tuple[float, float, float] = (0.2, 0.2, 0.2)
    dbeta_scale: tuple[float, float, float] = (0.2, 0.2, 0.2)

    @classmethod
    def from_airframe(cls, af: Airframe) -> ActuatorParams:
        m, t = af.blade_main, af.blade_tail
        lo = (m.pitch_min - m.theta0, t.pitch_min - t.theta0, m.pitch_min - m.theta0)
        hi = (m.pitch_max - m.theta0, t.pitch_max - t.theta0, m.pitch_max - m.theta0)
        sc = (m.dbeta_scale, t.dbeta_scale, m.dbeta_scale)
        return cls(af.omega_main_max, af.omega_tail_max, af.tilt_max, af.motor_tau, af.servo_tau,
                   af.servo_rate_max, af.pitch_tau, af.pitch_rate_max, lo, hi, sc)


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def command_targets(cmd: ActuatorCommand, params: ActuatorParams, current: np.ndarray) -> np.ndarray:
    """Physical actuator targets ``(ω1*, ω2*, ω3*, α1*, α3*, δβ1*, δβ2*, δβ3*)`` of a normalised command.

    Parameters
    ----------
    cmd : the normalised command (design.md §6.1).
    params : limits.
    current : (8,) present actuator state; a non-finite tilt or pitch channel holds its present value.
    """
    armed = bool(cmd.armed)
    if armed:  # (no closures: this runs every step)
        v = float(cmd.w1)
        w1 = _clip(v, 0.0, 1.0) if math.isfinite(v) else 0.0
        v = float(cmd.tail)
        s = _clip(v, -1.0, 1.0) if math.isfinite(v) else 0.0
        v = float(cmd.w3)
        w3 = _clip(v, 0.0, 1.0) if math.isfinite(v) else 0.0
    else:
        w1 = s = w3 = 0.0
    tilt_max = params.tilt_max
    v = float(cmd.a1)
    a1 = _clip(v, -1.0, 1.0) * tilt_max if math.isfinite(v) else float(current[3])
    v = float(cmd.a3)
    a3 = _clip(v, -1.0, 1.0) * tilt_max if math.isfinite(v) else float(current[4])
    w_max = params.omega_main_max
    lo, hi, sc = params.dbeta_lo, params.dbeta_hi, params.dbeta_scale
    v = float(cmd.b1)
    b1 = _clip(_clip(v, -1.0, 1.0) * sc[0], lo[0], hi[0]) if math.isfinite(v) else float(current[5])
    v = float(cmd.b2)
    b2 = _clip(_clip(v, -1.0, 1.0) * sc[1], lo[1], hi[1]) if math.isfinite(v) else float(current[6])
    v = float(cmd.b3)
    b3 = _clip(_clip(v, -1.0, 1.0) * sc[2], lo[2], hi[2]) if math.isfinite(v) else float(current[7])
    return np.array([w1 * w_max, s * params.omega_tail_max, w3 * w_max, a1, a3, b1, b2, b3])


def actuator_step(act: np.ndarray, target: np.ndarray, params: ActuatorParams, h: float) -> np.ndarray:
    """Advance the actuator state by one physics step ``h`` [s] (module docstring equations)."""
    out = np.empty(8)
    motor_decay = math.exp(-h / params.motor_tau)
    for i in range(3):
        out[i] = target[i] + (act[i] - target[i]) * motor_decay
    servo_gain = 1.0 - math.exp(-h / params.servo_tau)
    dmax = params.servo_rate_max * h
    for i in (3, 4):
        out[i] = _clip(act[i] + _clip((target[i] - act[i]) * servo_gain, -dmax, dmax),
                       -params.tilt_max, params.tilt_max)
    pitch_gain = 1.0 - math.exp(-h / params.pitch_tau)
    pmax = params.pitch_rate_max * h
    for k, i in enumerate((5, 6, 7)):
        out[i] = _clip(act[i] + _clip((target[i] - act[i]) * pitch_gain, -pmax, pmax),
                       params.dbeta_lo[k], params.dbeta_hi[k])
    return out


def state_to_array(s: ActuatorState) -> np.ndarray:
    """ActuatorState -> ``(ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)``."""
    return np.array([s.omega1, s.omega2, s.omega3, s.alpha1, s.alpha3, s.dbeta1, s.dbeta2, s.dbeta3],
                    dtype=float)


def array_to_state(a: np.ndarray) -> ActuatorState:
    """``(ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)`` -> ActuatorState."""
    v = a.tolist()
    return ActuatorState(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7])
