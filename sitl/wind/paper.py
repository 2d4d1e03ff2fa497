"""The paper's wind (Taherinezhad & Ramirez-Serrano 2023, §5.2, Eq. 44-47; design.md §3.5).

The wind field (shared by ``paper`` and ``paper-physical``)::

    V(h, t) = V0 (max(h, h_min) / h0)^P · e(t)                       (Eq. 44, times the envelope)
    ψ_w ← ψ_w + U(0, 1) rad   at t = k · azimuth_interval, k = 1, 2, ...   (Eq. 45)
    w_W = V (cos ψ_w, sin ψ_w, 0)                 (direction blown toward, from W x toward W y)

with h the height above the ground (W z). The gust envelope e(t) ∈ [gust_min_ratio, 1]
reproduces Fig. 9 (dips to 2.1 m/s, gradual recovery to 5 m/s): in each cycle
``[k T, (k + 1) T)`` of length ``T = gust_interval`` a seeded depth
``d_k = r + (1 - r) U(0, 1)`` (r = gust_min_ratio) is drawn; e falls from 1 to d_k over
``gust_fall_time`` by a half-cosine, then rises back to 1 by a half-cosine over the rest of
the cycle (continuous and C1). At h = h0 the speed therefore stays in [r V0, V0] = [2.1, 5]
m/s. Envelope and azimuth each have their own generator, drawn at their own event times, so
the field as a function of (t, h) does not depend on the step size.

``paper`` (reproduction, Eq. 46-47 as printed, oddities kept)::

    F_x = S_ex A V² cos ψ_w,   F_y = S_ey A V² sin ψ_w,   F_z = 0             (body x, y)
    S_ex = S_l sθ cψ + S_f cθ cψ,   S_ey = S_l cφ cψ + S_f sφ cψ

Oddities kept: the azimuth step is always positive (the wind turns one way); ψ_w is used as
if it were measured in the body frame; both areas carry cos ψ of the vehicle heading, so
the force vanishes at ψ = ±90° and reverses beyond; the vehicle's own velocity is ignored.
The force is at most A V0² sqrt(S_l² + S_f²) ≈ 0.92 N (0.74 N level).

``paper-physical`` (what changed, and only that): the same field w_W; the force is the drag of
:func:`sitl.wind.base.drag_force_B` — (1) the air-relative velocity w_W - v_W replaces the wind
speed, (2) it is resolved into B with R_WBᵀ instead of splitting V² by cos/sin ψ_w in body
axes, (3) the areas are the fixed per-axis faces (S_f, S_l, S_top) instead of S_ex, S_ey, so
there is no cos ψ factor and no sθ/sφ area mixing (the rotation does the projection), and
(4) a z force from the top face exists. Level, at rest, heading 0 it equals ``paper``.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.wind.base import WindParams, child_generators, drag_force_B

__all__ = ["PaperWindField", "PaperWind", "PaperPhysicalWind"]


class PaperWindField:
    """The seeded field of Eq. 44-45 with the gust envelope: ``advance(t_s, h) -> (V, ψ_w)``."""

    def __init__(self, params: WindParams, seed: int | np.random.SeedSequence) -> None:
        self.p = params
        self._rng_env, self._rng_az = child_generators(seed, 2)
        self._cycle = 0                                  # current envelope cycle k
        self._depth = self._draw_depth()                 # d_k
        self._az_steps = 0                               # azimuth steps applied so far
        self.azimuth = float(params.azimuth0)            # ψ_w [rad]

    def _draw_depth(self) -> float:
        r = self.p.gust_min_ratio
        return r + (1.0 - r) * float(self._rng_env.random())

    def envelope(self, t_s: float) -> float:
        """Advance the envelope to ``t_s`` and return e(t) in [gust_min_ratio, 1]."""
        T = self.p.gust_interval
        while t_s >= (self._cycle + 1) * T:
            self._cycle += 1
            self._depth = self._draw_depth()
        s = t_s - self._cycle * T
        tf = self.p.gust_fall_time
        drop = 1.0 - self._depth
        if s < tf:
            return 1.0 - drop * 0.5 * (1.0 - math.cos(math.pi * s / tf))
        return self._depth + drop * 0.5 * (1.0 - math.cos(math.pi * (s - tf) / (T - tf)))

    def advance(self, t_s: float, h_m: float) -> tuple[float, float]:
        """Wind speed V [m/s] at height ``h_m`` and azimuth ψ_w [rad] at time ``t_s``."""
        p = self.p
        while t_s >= (self._az_steps + 1) * p.azimuth_interval:
            self._az_steps += 1
            self.azimuth += float(self._rng_az.random())     # Eq. 45: ψ_w ← ψ_w + rand(0, 1)
        h = h_m if h_m > p.h_min else p.h_min
        speed = p.V0 * (h / p.h0) ** p.P * self.envelope(t_s)   # Eq. 44 times the envelope
        return speed, self.azimuth


class _OnPaperField:
    """A wind model on the paper's field: the field, and the speed and azimuth of the last update."""

    def __init__(self, params: WindParams, seed: int | np.random.SeedSequence) -> None:
        self.p = params
        self.field = PaperWindField(params, seed)
        self.last_speed = 0.0
        self.last_azimuth = float(params.azimuth0)

    def _advance(self, t_s: float, pos_W: np.ndarray) -> tuple[float, float]:
        """The field's (V [m/s], ψ_w [rad]) at ``t_s`` and the height ``pos_W[2]``, kept as last_*."""
        V, psi_w = self.field.advance(t_s, float(pos_W[2]))
        self.last_speed, self.last_azimuth = V, psi_w
        return V, psi_w


class PaperWind(_OnPaperField):
    """``paper``: Eq. 46-47 reproduced as written (module docstring)."""

    def __init__(self, params: WindParams, seed: int | np.random.SeedSequence) -> None:
        super().__init__(params, seed)
        self._S_l = params.S_lateral
        self._S_f = params.S_front

    def update(self, t_s: float, pos_W: np.ndarray, vel_W: np.ndarray,
               R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (F_B [N], w_W [m/s]); vel_W is ignored, as in the paper."""
        V, psi_w = self._advance(t_s, pos_W)
        # ZYX angles of R_WB (autopilot.model.frames.euler_from_R, inlined for speed)
        s_theta = -float(R_WB[2, 0])
        s_theta = 1.0 if s_theta > 1.0 else (-1.0 if s_theta < -1.0 else s_theta)
        c_theta = math.sqrt(1.0 - s_theta * s_theta)
        phi = math.atan2(R_WB[2, 1], R_WB[2, 2])
        c_psi = math.cos(math.atan2(R_WB[1, 0], R_WB[0, 0]))
        S_ex = self._S_l * s_theta * c_psi + self._S_f * c_theta * c_psi          # Eq. 47
        S_ey = self._S_l * math.cos(phi) * c_psi + self._S_f * math.sin(phi) * c_psi
        q = self.p.A * V * V
        c_w, s_w = math.cos(psi_w), math.sin(psi_w)
        force_B = np.array([S_ex * q * c_w, S_ey * q * s_w, 0.0])                 # Eq. 46
        wind_W = np.array([V * c_w, V * s_w, 0.0])
        return force_B, wind_W


class PaperPhysicalWind(_OnPaperField):
    """``paper-physical``: the paper's field with air-relative drag resolved into B."""

    def __init__(self, params: WindParams, seed: int | np.random.SeedSequence) -> None:
        super().__init__(params, seed)
        self._areas = tuple(params.areas_B().tolist())

    def update(self, t_s: float, pos_W: np.ndarray, vel_W: np.ndarray,
               R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (F_B [N], w_W [m/s]) with F_B the drag of the air-relative velocity."""
        V, psi_w = self._advance(t_s, pos_W)
        wind_W = np.array([V * math.cos(psi_w), V * math.sin(psi_w), 0.0])
        return drag_force_B(self.p.A, self._areas, wind_W, vel_W, R_WB), wind_W
