"""What the viewer draws, as pure geometry: the vehicle, its rotors and their thrust (design.md §7.5).

Everything here is in the paper's frames (design.md §2): body B forward-left-up, world W
z up, the rotor positions p1, p2, p3 and thrust axes n1, n2, n3 of design.md §3.2; values
in, arrays out, no viewer. :mod:`gcs_scripts.view.stream` logs these arrays under the
vehicle's pose (so they are given in B) and the errors as time series.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from autopilot.model import frames
from autopilot.model.airframe import Airframe

__all__ = ["ViewSample", "VehicleGeometry", "tracking_errors", "tracking_error_columns", "channel_group",
           "ROTOR_SEGMENTS"]

#: Points on each rotor's disc outline.
ROTOR_SEGMENTS = 24


@dataclass(frozen=True)
class ViewSample:
    """One instant of a flight, as the viewer shows it (paper frames, SI).

    t_s : simulation time [s] (the viewer's timeline).
    pos_W : (3,) position, W [m]; q_WB : (4,) attitude (w, x, y, z).
    pos_d_W : (3,) desired position [m], or None when unknown.
    euler_d : (phi_d, theta_d, psi_d) desired attitude [rad]; a NaN entry is not plotted.
    actuators : channel name -> value, whatever the source carries: rotor speeds ``omega1``,
        ``omega2`` (tail, signed), ``omega3`` [rad/s]; tilts ``alpha1``, ``alpha3`` [rad]; and
        any other channel (blade pitch ``beta*`` [rad], ...) as it comes.
    """

    t_s: float
    pos_W: np.ndarray
    q_WB: np.ndarray
    pos_d_W: np.ndarray | None = None
    euler_d: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    actuators: Mapping[str, float] = field(default_factory=dict)


def tracking_errors(sample: ViewSample) -> tuple[np.ndarray, np.ndarray]:
    """(position error (3,) [m], attitude error (3,) [rad]): actual minus desired, W frame and
    ZYX Euler angles; angle differences wrapped to (-pi, pi]; NaN where the desired is unknown."""
    euler = np.asarray(frames.euler_from_quat(sample.q_WB), dtype=float)
    pos_err = (np.full(3, np.nan) if sample.pos_d_W is None
               else np.asarray(sample.pos_W, dtype=float) - np.asarray(sample.pos_d_W, dtype=float))
    d = euler - np.asarray(sample.euler_d, dtype=float)
    att_err = np.where(np.isfinite(d), (d + math.pi) % (2.0 * math.pi) - math.pi, np.nan)
    return pos_err, att_err


def tracking_error_columns(pos_W, q_WB, pos_d_W, euler_d) -> tuple[np.ndarray, np.ndarray]:
    """:func:`tracking_errors` over N samples at once: arrays (N, 3), (N, 4), (N, 3), (N, 3) in,
    (position errors (N, 3), attitude errors (N, 3)) out."""
    q = np.asarray(q_WB, dtype=float)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    euler = np.column_stack([
        np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
        np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0)),
        np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)),
    ])
    d = euler - np.asarray(euler_d, dtype=float)
    with np.errstate(invalid="ignore"):
        att = (d + math.pi) % (2.0 * math.pi) - math.pi
    return np.asarray(pos_W, dtype=float) - np.asarray(pos_d_W, dtype=float), att


def channel_group(name: str) -> str:
    """The plot an actuator channel belongs to: its name without the rotor number
    (``omega1`` -> ``omega``, ``beta3`` -> ``beta``)."""
    return re.sub(r"\d+$", "", name) or name


class VehicleGeometry:
    """The airframe's drawing in B: arms, tail boom, rotor discs and thrust arrows.

    Parameters
    ----------
    airframe : the vehicle model (rotor positions, dihedral, thrust constants).
    arrow_m_per_N : thrust arrow length per newton [m/N] (default: the hover thrust of one main
        rotor, m g / 2, draws 0.5 m).
    """

    def __init__(self, airframe: Airframe, arrow_m_per_N: float | None = None):
        self.af = airframe
        self.hub_B = np.vstack([airframe.p1, airframe.p2, airframe.p3])  # rows: rotor 1, tail, rotor 3
        self.radius_m = np.array([airframe.r_main, airframe.r_tail, airframe.r_main])
        self.arrow_m_per_N = (1.0 / airframe.hover_thrust if arrow_m_per_N is None
                              else float(arrow_m_per_N))

    def frame_segments(self) -> list[np.ndarray]:
        """The rigid structure in B: the arm from rotor 1 to rotor 3 through the body's centre,
        and the tail boom from the centre to the tail rotor (each an (N, 3) polyline)."""
        c = np.zeros(3)
        return [np.vstack([self.af.p1, c, self.af.p3]), np.vstack([c, self.af.p2])]

    def axes(self, alpha1: float, alpha3: float) -> np.ndarray:
        """(3, 3) thrust axes n1, n2, n3 (rows) in B for the tilts (design.md §3.2)."""
        return np.vstack(self.af.rotor_axes(alpha1, alpha3))

    def thrusts_N(self, omega1: float, omega2: float, omega3: float) -> np.ndarray:
        """(3,) thrust along each axis [N]: k_T ω² for the mains, k_T2 ω2|ω2| for the tail
        (negative when it is reversed; paper Eq. 3)."""
        kT, kT2 = self.af.k_T_main, self.af.k_T_tail
        return np.array([kT * omega1 * omega1, kT2 * omega2 * abs(omega2), kT * omega3 * omega3])

    @staticmethod
    def disc_outline(radius_m: float) -> np.ndarray:
        """A rotor disc's closed outline (ROTOR_SEGMENTS + 1, 3) in the rotor's own frame: a circle
        of ``radius_m`` about its hub in the plane normal to its z axis (the thrust axis)."""
        ang = np.linspace(0.0, 2.0 * math.pi, ROTOR_SEGMENTS + 1)
        return np.column_stack([radius_m * np.cos(ang), radius_m * np.sin(ang), np.zeros_like(ang)])

    @staticmethod
    def disc_quaternions(axes: np.ndarray) -> np.ndarray:
        """(3, 4) quaternions (w, x, y, z) turning B's z axis onto each thrust axis (rows of
        ``axes``, unit): the rotor frames in B, by the shortest rotation (half-way vector form)."""
        z = np.array([0.0, 0.0, 1.0])
        out = np.empty((len(axes), 4))
        for i, n in enumerate(np.asarray(axes, dtype=float)):
            w = 1.0 + float(n @ z)
            v = np.cross(z, n)
            if w < 1e-9:  # n = -z: half a turn about x
                out[i] = (0.0, 1.0, 0.0, 0.0)
                continue
            q = np.array([w, *v])
            out[i] = q / np.linalg.norm(q)
        return out

    def thrust_arrows(self, actuators: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(hubs (3, 3), arrow vectors (3, 3) in B [m], rotor axes (3, 3)) from the actuator
        channels ``omega1``, ``omega2``, ``omega3``, ``alpha1``, ``alpha3`` (missing: 0)."""
        g = {k: float(actuators.get(k, 0.0)) for k in ("omega1", "omega2", "omega3", "alpha1", "alpha3")}
        axes = self.axes(g["alpha1"], g["alpha3"])
        thrust = self.thrusts_N(g["omega1"], g["omega2"], g["omega3"])
        return self.hub_B, axes * (thrust * self.arrow_m_per_N)[:, None], axes

    def thrust_columns(self, omega1, omega2, omega3, alpha1, alpha3) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`thrust_arrows` and :meth:`disc_quaternions` over N samples (arrays (N,)):
        (arrows (N, 3, 3) in B [m], rotor-frame quaternions (N, 3, 4), w first)."""
        a1, a3 = np.asarray(alpha1, dtype=float), np.asarray(alpha3, dtype=float)
        sg, cg = math.sin(self.af.dihedral), math.cos(self.af.dihedral)
        n = len(a1)
        axes = np.zeros((n, 3, 3))
        axes[:, 0] = np.column_stack([np.sin(a1), -sg * np.cos(a1), cg * np.cos(a1)])
        axes[:, 1, 2] = 1.0
        axes[:, 2] = np.column_stack([np.sin(a3), sg * np.cos(a3), cg * np.cos(a3)])
        w1, w2, w3 = (np.asarray(w, dtype=float) for w in (omega1, omega2, omega3))
        thrust = np.column_stack([self.af.k_T_main * w1 * w1, self.af.k_T_tail * w2 * np.abs(w2),
                                  self.af.k_T_main * w3 * w3])
        arrows = axes * (thrust * self.arrow_m_per_N)[:, :, None]
        # shortest rotation z -> n: q = (1 + n_z, z x n) normalised, z x n = (-n_y, n_x, 0)
        q = np.stack([1.0 + axes[..., 2], -axes[..., 1], axes[..., 0], np.zeros((n, 3))], axis=-1)
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        return arrows, q

