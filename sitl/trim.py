"""Numerical trim of the full plant (design.md §3.3, §4.6, §7: "start at the full-plant trim").

Given a pitch θ and a yaw ψ, at zero velocity and zero body rates and clear of the ground,
solve the six unknowns ``(ω1, ω2 (signed), ω3, α1, α3, φ)`` so that the six accelerations of
the full plant vanish (all three linear, all three angular). The full plant's trim is not
symmetric: the tail must supply the pitch moment of the main rotors' reaction torques leaning
with the dihedral (≈ −0.99 N·m in hover), and the roll angle and the two tilts absorb the side
force and the tail's reaction torque. The controller model's trim (``K⁻¹``, Y and the c·sin γ
terms dropped) is only the starting guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import fsolve

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ActuatorCommand, ActuatorState
from autopilot.model.frames import quat_from_euler
from sitl.dynamics import N_STATE, Dynamics
from sitl.ground import GroundParams

__all__ = ["Trim", "TrimError", "solve_trim", "trim_residual"]

#: The trim is accepted when every acceleration is below this [m/s², rad/s²].
TRIM_TOLERANCE = 1e-9
_NO_GROUND = GroundParams(enabled=False, stiffness=1.0, damping=0.0, friction=0.0, friction_speed=1.0,
                          gear_x=0.0, gear_y=0.0, gear_height=0.0)


class TrimError(ValueError):
    """No trim within the actuator limits (or the solver did not converge)."""


@dataclass(frozen=True)
class Trim:
    """A full-plant equilibrium at rest.

    actuators : physical actuator state (rad/s, rad; the tail speed signed).
    phi, theta, psi : ZYX Euler angles [rad] (phi solved; theta, psi given).
    command : the same actuator state as a normalised, armed :class:`ActuatorCommand`
        (time_us 0), so that the actuator dynamics hold it in steady state.
    residual : max |acceleration| at the solution [m/s² or rad/s²].
    """

    actuators: ActuatorState
    phi: float
    theta: float
    psi: float
    command: ActuatorCommand
    residual: float

    @property
    def q_WB(self) -> np.ndarray:
        """Attitude quaternion (scalar first)."""
        return quat_from_euler(self.phi, self.theta, self.psi)


def _state(phi: float, theta: float, psi: float) -> np.ndarray:
    x = np.zeros(N_STATE)
    x[6:10] = quat_from_euler(phi, theta, psi)
    return x


def trim_residual(dyn: Dynamics, act: np.ndarray, phi: float, theta: float, psi: float) -> np.ndarray:
    """The six accelerations (linear W [m/s²], angular B [rad/s²]) at rest with ``act``."""
    dx, _ = dyn.derivatives(_state(phi, theta, psi), np.asarray(act, dtype=float), np.zeros(3))
    return np.concatenate([dx[3:6], dx[10:13]])


def _initial_guess(af: Airframe, theta: float) -> np.ndarray:
    """Controller-model trim: K U = (0, 0, 0, X, Z) with the weight in B at phi = 0."""
    w = af.mass * af.gravity
    u = af.K_inv @ np.array([0.0, 0.0, 0.0, -w * math.sin(theta), w * math.cos(theta)])
    w1 = math.sqrt(math.hypot(u[0], u[1]))
    w3 = math.sqrt(math.hypot(u[2], u[3]))
    return np.array([w1 / af.omega_main_max, u[4] / af.omega_tail_max**2, w3 / af.omega_main_max,
                     math.atan2(u[1], u[0]), math.atan2(u[3], u[2]), 0.0])


def solve_trim(af: Airframe, theta: float, psi: float = 0.0, backend: str = "numba") -> Trim:
    """Solve the full-plant trim at pitch ``theta`` and yaw ``psi`` [rad] (module docstring).

    Raises
    ------
    TrimError
        if the solver does not reach :data:`TRIM_TOLERANCE` or the solution breaks a limit
        (rotor speed, tilt, a negative tail thrust for a non-reversible tail).
    """
    dyn = Dynamics(af, _NO_GROUND, rate_hz=1.0, backend=backend)

    def actuators(z):
        # unknowns: w1/w_max, (w2|w2|)/w2_max^2 (linear in the tail thrust: no singularity at 0),
        # w3/w_max, alpha1, alpha3, phi
        w2 = math.copysign(math.sqrt(abs(z[1])), z[1]) * af.omega_tail_max
        return np.array([z[0] * af.omega_main_max, w2, z[2] * af.omega_main_max, z[3], z[4], 0.0, 0.0, 0.0])

    def f(z):
        return trim_residual(dyn, actuators(z), z[5], theta, psi)

    z, _info, ier, msg = fsolve(f, _initial_guess(af, theta), xtol=1e-14, full_output=True)
    for _ in range(3):  # polish with Newton steps on a central-difference Jacobian
        r = f(z)
        if np.max(np.abs(r)) < 1e-13:
            break
        J = np.empty((6, 6))
        for j in range(6):
            dz = np.zeros(6)
            dz[j] = 1e-7
            J[:, j] = (f(z + dz) - f(z - dz)) / 2e-7
        try:
            z = z - np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
    residual = float(np.max(np.abs(f(z))))
    if not residual < TRIM_TOLERANCE:
        raise TrimError(f"trim at theta={theta:.4f}, psi={psi:.4f} did not converge "
                        f"(residual {residual:.3g}; {msg})")
    act = actuators(z)
    phi = float(math.remainder(z[5], 2 * math.pi))
    if act[0] < 0 or act[2] < 0:  # the sign of a main rotor speed is immaterial (thrust ~ omega^2)
        act[0], act[2] = abs(act[0]), abs(act[2])
    if (act[0] > af.omega_main_max or act[2] > af.omega_main_max or abs(act[1]) > af.omega_tail_max
            or abs(act[3]) > af.tilt_max or abs(act[4]) > af.tilt_max):
        raise TrimError(f"trim at theta={theta:.4f} needs actuators beyond their limits: {act}")
    cmd = ActuatorCommand(time_us=0, w1=float(act[0] / af.omega_main_max),
                          tail=float(act[1] / af.omega_tail_max), w3=float(act[2] / af.omega_main_max),
                          a1=float(act[3] / af.tilt_max), a3=float(act[4] / af.tilt_max), armed=True)
    state = ActuatorState(float(act[0]), float(act[1]), float(act[2]), float(act[3]), float(act[4]))
    return Trim(actuators=state, phi=phi, theta=float(theta), psi=float(psi), command=cmd,
                residual=residual)
