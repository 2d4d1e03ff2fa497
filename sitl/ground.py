"""Ground contact at world z = 0 (design.md §3.4: rest, touchdown, takeoff; no tunnelling).

Model: four landing feet, fixed points ``p_k`` in B (``(±gear_x, ±gear_y, -gear_height)``),
each a one-sided spring-damper along world z with regularised Coulomb friction in the
world x-y plane. For a foot at world height ``z_k = (r + R_WB p_k)_z < 0`` with velocity
``v_k = v + R_WB (Ω × p_k)``::

    N_k   = max(0, k_f (-z_k) - c_f v_kz)                       (no pull-down, no sticking)
    F_t,k = -μ N_k v_t,k / max(|v_t,k|, v_eps)                  (Coulomb, viscous below v_eps)
    F_B  += R_WBᵀ F_W,k,    τ_B += p_k × (R_WBᵀ F_W,k)

with ``k_f`` and ``c_f`` the per-vehicle stiffness and damping split equally among the
feet. Several feet give the levelling moment and the yaw friction torque on their own.
The contact force is a real force on the body, so it is part of the specific force: at
rest the accelerometer reads ``(0, 0, +g)`` in B.

Why this is stable at 1 kHz RK4 (checked by ``tests/unit/test_ground.py``): with the defaults
(4e5 N/m, 2800 N·s/m, feet at ±0.15 m) the stiffest contact modes are heave
``s ≈ -280 ± 40j`` and roll ``s ≈ -175, -770`` 1/s, and the friction mode
``μ m g / (m v_eps) ≈ 390`` 1/s: ``|s| h < 0.8``, well inside RK4's stability region
(``|s| h < 2.78`` on the real axis). The static sink is ``m g / k ≈ 0.12 mm``; a 0.5 m
drop (3.1 m/s) penetrates about ``v / (ω_n e) ≈ 4 mm`` (measured 3.9 mm) and hops at most
5 mm as the one-sided damper lets go (ζ ≈ 0.99). The regularised friction lets a vehicle
pushed sideways on the ground creep at ``F v_eps / (μ N)``: 0.4 mm/s under the paper wind's
0.7 N.

This module holds the parameters and the readable numpy reference of the contact; the
fused numba kernel in :mod:`sitl.dynamics` implements the same equations in scalar form
and is tested against :func:`contact_wrench`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.model.airframe import ConfigError
from sitl.config import section_to_kwargs

__all__ = ["GroundParams", "contact_wrench", "rest_height"]


@dataclass(frozen=True)
class GroundParams:
    """The ``ground`` section of params/sim.yaml.

    enabled : contact on/off.
    stiffness : contact spring for the whole vehicle [N/m], split among the feet.
    damping : contact damper for the whole vehicle [N·s/m], split among the feet.
    friction : Coulomb coefficient μ [-].
    friction_speed : slip speed v_eps below which friction is viscous [m/s].
    gear_x, gear_y : half-spacing of the feet along body x and y [m].
    gear_height : feet below the centre of mass along body z [m] (0: the CoM rests at z = 0).
    """

    enabled: bool
    stiffness: float
    damping: float
    friction: float
    friction_speed: float
    gear_x: float
    gear_y: float
    gear_height: float

    @classmethod
    def from_section(cls, section: dict) -> GroundParams:
        """Validate and build from ``load_sim_config(...)["ground"]``."""
        kw = section_to_kwargs(section, cls, "ground")
        if not isinstance(kw["enabled"], bool):
            raise ConfigError("sim config [ground]: 'enabled' must be true or false")
        out = {"enabled": kw["enabled"]}
        for name in ("stiffness", "damping", "friction", "friction_speed", "gear_x", "gear_y",
                     "gear_height"):
            v = kw[name]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"sim config [ground]: '{name}' must be a finite number, got {v!r}")
            if v < 0 or (v == 0 and name in ("stiffness", "friction_speed")):
                raise ConfigError(f"sim config [ground]: '{name}' out of range: {v!r}")
            out[name] = float(v)
        return cls(**out)

    @property
    def feet_B(self) -> np.ndarray:
        """Foot positions in B, shape (4, 3) [m]."""
        x, y, h = self.gear_x, self.gear_y, self.gear_height
        return np.array([[x, y, -h], [x, -y, -h], [-x, y, -h], [-x, -y, -h]])


def rest_height(ground: GroundParams, weight_N: float) -> float:
    """CoM height [m] of the level vehicle resting on its feet (static spring sink included)."""
    return ground.gear_height - weight_N / ground.stiffness


def contact_wrench(pos_W: np.ndarray, vel_W: np.ndarray, R_WB: np.ndarray, omega_B: np.ndarray,
                   ground: GroundParams) -> tuple[np.ndarray, np.ndarray]:
    """Contact force and moment in B (reference implementation, module docstring equations).

    Parameters
    ----------
    pos_W, vel_W : (3,) CoM position [m] and velocity [m/s], world z-up.
    R_WB : (3, 3) body-to-world rotation.
    omega_B : (3,) body rates [rad/s].
    ground : contact parameters.

    Returns
    -------
    force_B [N], moment_B [N·m] about the CoM, both (3,).
    """
    force_B = np.zeros(3)
    moment_B = np.zeros(3)
    if not ground.enabled:
        return force_B, moment_B
    feet = ground.feet_B
    k_f = ground.stiffness / len(feet)
    c_f = ground.damping / len(feet)
    for p in feet:
        z = pos_W[2] + R_WB[2] @ p
        if z >= 0.0:
            continue
        v = vel_W + R_WB @ np.cross(omega_B, p)
        n = max(0.0, -k_f * z - c_f * v[2])
        vt = math.hypot(v[0], v[1])
        scale = -ground.friction * n / max(vt, ground.friction_speed)
        f_B = R_WB.T @ np.array([scale * v[0], scale * v[1], n])
        force_B += f_B
        moment_B += np.cross(p, f_B)
    return force_B, moment_B
