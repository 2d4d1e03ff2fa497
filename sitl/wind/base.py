"""The wind models' common ground: the interface, the settings, the seeding and the drag (design.md §3.5).

Every model is a :class:`WindModel`: one ``update(t_s, pos_W, vel_W, R_WB)`` per link step
returning the wind force on the body at the centre of mass (B frame, forward-left-up) and
the wind velocity (W frame, z up). The plant holds the force constant over its physics
substeps. The models and the factory are in :mod:`sitl.wind`.

Physical drag (``paper-physical``, ``dryden``, ``gust``): the paper's cube with one area per
body axis, ``S_B = (S_f, S_l, S_top)``, and the paper's pressure factor ``A = ρ/2``::

    v_rel_B = R_WBᵀ (w_W - v_W),     F_B,i = A S_i |v_rel_B| v_rel_B,i

which equals the paper's Eq. 46 (``F_x = S_f A V² cos ψ_w``, ``F_y = S_l A V² sin ψ_w``) for
a vehicle level at rest with heading 0, and is physical everywhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from autopilot.model.airframe import ConfigError
from sitl.config import section_to_kwargs

__all__ = ["WindModel", "WindParams", "NoWind", "child_generators", "drag_force_B"]

class WindModel(Protocol):
    """One wind model (STYLE habit 4). ``last_speed`` [m/s] and ``last_azimuth`` [rad] hold the
    values of the latest update, for logging and plots."""

    last_speed: float
    last_azimuth: float

    def update(self, t_s: float, pos_W: np.ndarray, vel_W: np.ndarray,
               R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance to ``t_s`` [s] (monotonic) and return ``(force_B [N], wind_velocity_W [m/s])``."""
        ...


@dataclass(frozen=True)
class WindParams:
    """The ``wind`` section of params/sim.yaml (units as there; angles in rad).

    model : the selected model name (the plant's choice; :func:`sitl.wind.make_wind` takes it separately).
    V0, h0, P : power-law profile V(h) = V0 (h/h0)^P [m/s, m, -] (paper Eq. 44).
    h_min : the height clamp of the profile [m].
    gust_min_ratio : lower bound of the seeded gust envelope of ``paper`` [-].
    gust_interval, gust_fall_time : envelope cycle length and the fall part of it [s].
    azimuth0 : initial wind azimuth ψ_w [rad] (from W x toward W y, direction blown toward).
    azimuth_interval : interval between the random azimuth steps [s] (paper Eq. 45).
    A : wind pressure factor [N·s²/m⁴] (= ρ/2).
    delta1, delta2, delta3 : fill factors of the lateral, frontal and top faces [-].
    h1, h2, h3 : cube dimensions [m] (S_l = δ1 h1 h2, S_f = δ2 h1 h3, S_top = δ3 h2 h3).
    dryden_sigma : turbulence σ for all three axes [m/s]; None for the MIL-HDBK-1797
        intensities from the mean wind.
    dryden_mean : mean wind W20 at 20 ft (6.096 m) [m/s] for ``dryden`` and ``gust``.
    mean_azimuth : direction of that mean wind [rad].
    dryden_min_airspeed : floor of the airspeed that converts scale lengths to times [m/s].
    gust_amplitude, gust_duration, gust_start, gust_period, gust_azimuth : the 1 - cos gust
        peak [m/s], length [s], first start [s], repeat period [s] (0: one gust), direction [rad].
    """

    model: str
    V0: float
    h0: float
    P: float
    h_min: float
    gust_min_ratio: float
    gust_interval: float
    gust_fall_time: float
    azimuth0: float
    azimuth_interval: float
    A: float
    delta1: float
    delta2: float
    delta3: float
    h1: float
    h2: float
    h3: float
    dryden_sigma: float | None
    dryden_mean: float
    mean_azimuth: float
    dryden_min_airspeed: float
    gust_amplitude: float
    gust_duration: float
    gust_start: float
    gust_period: float
    gust_azimuth: float

    @classmethod
    def from_section(cls, section: dict) -> WindParams:
        """Build from ``load_sim_config()['wind']``; unknown or missing keys raise ConfigError."""
        p = cls(**section_to_kwargs(section, cls, "wind"))
        positive = ("h0", "h_min", "gust_interval", "gust_fall_time", "azimuth_interval",
                    "dryden_min_airspeed", "gust_duration")
        for name in positive:
            if not getattr(p, name) > 0.0:
                raise ConfigError(f"sim config [wind]: {name} must be > 0, got {getattr(p, name)}")
        if not 0.0 <= p.gust_min_ratio <= 1.0:
            raise ConfigError(f"sim config [wind]: gust_min_ratio must be in [0, 1], got {p.gust_min_ratio}")
        if not p.gust_fall_time < p.gust_interval:
            raise ConfigError("sim config [wind]: gust_fall_time must be shorter than gust_interval")
        if p.dryden_sigma is not None and p.dryden_sigma < 0.0:
            raise ConfigError(f"sim config [wind]: dryden_sigma must be >= 0 or null, got {p.dryden_sigma}")
        if p.gust_period != 0.0 and p.gust_period < p.gust_duration:
            raise ConfigError("sim config [wind]: gust_period must be 0 or >= gust_duration")
        return p

    @property
    def S_lateral(self) -> float:
        """S_l = δ1 h1 h2 [m²] (paper Eq. 47)."""
        return self.delta1 * self.h1 * self.h2

    @property
    def S_front(self) -> float:
        """S_f = δ2 h1 h3 [m²] (paper Eq. 47)."""
        return self.delta2 * self.h1 * self.h3

    @property
    def S_top(self) -> float:
        """S_top = δ3 h2 h3 [m²] (not in the paper: the face the physical models need for z)."""
        return self.delta3 * self.h2 * self.h3

    def areas_B(self) -> np.ndarray:
        """Per-body-axis drag areas (S_f, S_l, S_top) [m²] of the physical models."""
        return np.array([self.S_front, self.S_lateral, self.S_top])


def child_generators(seed: int | np.random.SeedSequence, n: int) -> list[np.random.Generator]:
    """``n`` independent generators derived from ``seed`` without mutating it.

    A :class:`~numpy.random.SeedSequence` passed in is not spawned from (that would change its
    state and break "same seed, same wind" when the caller reuses it): the children are built
    from its entropy and spawn key directly, exactly as ``spawn`` would.
    """
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return [np.random.Generator(np.random.PCG64(
        np.random.SeedSequence(ss.entropy, spawn_key=tuple(ss.spawn_key) + (i,), pool_size=ss.pool_size)))
        for i in range(n)]


def drag_force_B(A: float, areas_B, wind_W: np.ndarray, vel_W: np.ndarray,
                 R_WB: np.ndarray) -> np.ndarray:
    """Physical wind force on the cube, B frame [N] (module docstring).

    F_B,i = A S_i |v_rel| v_rel_B,i with v_rel_B = R_WBᵀ (wind_W - vel_W).

    Parameters
    ----------
    A : pressure factor [N·s²/m⁴].
    areas_B : the three per-axis areas (S_x, S_y, S_z) [m²] (a tuple is fastest).
    wind_W, vel_W : wind and vehicle velocity, W frame [m/s], arrays of shape (3,).
    R_WB : body-to-world rotation, (3, 3).
    """
    wx, wy, wz = wind_W.tolist()
    vx, vy, vz = vel_W.tolist()
    rx, ry, rz = wx - vx, wy - vy, wz - vz
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R_WB.tolist()
    bx = r00 * rx + r10 * ry + r20 * rz            # v_rel_B = R_WBᵀ v_rel_W, in scalars for speed
    by = r01 * rx + r11 * ry + r21 * rz
    bz = r02 * rx + r12 * ry + r22 * rz
    k = A * math.sqrt(bx * bx + by * by + bz * bz)
    sx, sy, sz = areas_B
    return np.array([k * sx * bx, k * sy * by, k * sz * bz])


class NoWind:
    """``none``: zero force, zero wind."""

    def __init__(self) -> None:
        self.last_speed = 0.0
        self.last_azimuth = 0.0
        self._zero_force = np.zeros(3)
        self._zero_wind = np.zeros(3)

    def update(self, t_s: float, pos_W: np.ndarray, vel_W: np.ndarray,
               R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return zeros (fresh copies, so callers may keep or modify them)."""
        return self._zero_force.copy(), self._zero_wind.copy()
