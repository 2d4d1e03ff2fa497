"""Dryden turbulence and discrete 1 - cos gusts on a mean wind (design.md §3.5, "beyond the paper").

Mean wind (both models): W(h) = W20 (max(h, h_min) / 20 ft)^P along ``mean_azimuth``, with
W20 = ``dryden_mean`` and the paper's power-law exponent P (MIL-HDBK-1797 writes a log law;
the 1/7 power law is the same shape within a few per cent over 1-30 m and keeps one profile
in the project).

``dryden`` — MIL-HDBK-1797 (= MIL-F-8785C) low-altitude forms, h in feet clamped to
[10, 1000] ft, u along the mean wind, v horizontal to its left, w up::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    σ_w = 0.1 W20,   σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4    (or all = dryden_sigma)
    H_u(s) = σ_u sqrt(2 L_u / (π V)) / (1 + τ_u s)                                 τ_i = L_i / V
    H_v(s) = σ_v sqrt(L_v / (π V)) (1 + √3 τ_v s) / (1 + τ_v s)²   (H_w likewise)

V is the mean airspeed |W(h) - v_W|, floored at ``dryden_min_airspeed`` (Taylor's frozen
turbulence for a hovering vehicle). Each filter runs normalised to unit variance and is
scaled by its σ at the output, so a changing intensity takes effect at once.

Discretisation (why σ is right at every dt): the filters are integrated *exactly* over each
step for continuous white noise of intensity q — the zero-order-hold transition e^{A dt}
and the exact process-noise covariance Q_d = ∫₀^dt e^{As} B q Bᵀ e^{Aᵀs} ds, sampled with
its Cholesky factor. For small dt, Q_d → q B Bᵀ dt: this is the white noise scaled with
1/√dt (sample variance q/dt, held over dt) that a peer simulator omits, and the exact form
keeps the stationary variance at exactly σ² for any dt/τ. First order (x = dt/τ)::

    u ← e^{-x} u + sqrt(1 - e^{-2x}) n

Second order, written as G(s) = √3 F + (1 - √3) F² with F = 1/(1 + τ s), i.e. two cascaded
lags x1 = F n, x2 = F x1, y = √3 x1 + (1 - √3) x2; with q = τ (unit output variance)::

    Φ = e^{-x} [[1, 0], [x, 1]],   Q_d = [[γ(1,2x)/2, γ(2,2x)/4], [γ(2,2x)/4, γ(3,2x)/8]]
    stationary covariance P = [[1/2, 1/4], [1/4, 1/4]]  (the initial state is drawn from it)

(γ the lower incomplete gamma function). The force is the physical drag of
:func:`sitl.wind.base.drag_force_B` with the air-relative velocity.

``gust`` — the mean wind plus discrete full 1 - cos pulses along ``gust_azimuth`` (horizontal)::

    v_g = (V_m / 2) (1 - cos(2π s / d))   for 0 <= s <= d,  s = t - t_n
    t_n = gust_start + n gust_period   (gust_period = 0: one gust)

(FAR 25.341 / MIL-HDBK-1797 discrete gust shape, in time instead of distance). Deterministic:
the seed is accepted for the common factory signature and not used.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.wind.base import WindParams, child_generators, drag_force_B

__all__ = [
    "FT_M",
    "DrydenWind",
    "DiscreteGustWind",
    "dryden_scales",
    "first_order_coeffs",
    "second_order_coeffs",
    "second_order_update",
]

#: One foot [m]: MIL-HDBK-1797's low-altitude forms are written in feet.
FT_M = 0.3048
#: W20 is defined at 20 ft (MIL-HDBK-1797).
H_W20_M = 20.0 * FT_M
#: Low-altitude model bounds (MIL-HDBK-1797: h < 1000 ft; 10 ft is its lowest tabled height).
H_LOW_MIN_FT = 10.0
H_LOW_MAX_FT = 1000.0
_SQRT3 = math.sqrt(3.0)
_SERIES_BELOW = 0.2     # use the power series of γ(n, y) for y below this (no cancellation)
_SERIES_TERMS = 11


def dryden_scales(h_m: float, w20: float, sigma: float | None) -> tuple[float, float, float, float, float]:
    """MIL-HDBK-1797 low-altitude scale lengths and intensities.

    Parameters
    ----------
    h_m : height above ground [m] (clamped to [10, 1000] ft).
    w20 : mean wind at 20 ft [m/s].
    sigma : fixed σ for all axes [m/s], or None for the handbook intensities.

    Returns
    -------
    (L_u, L_v, L_w, sigma_uv, sigma_w) : scale lengths [m] (L_v = L_u) and intensities [m/s].
    """
    h_ft = min(max(h_m / FT_M, H_LOW_MIN_FT), H_LOW_MAX_FT)
    k = 0.177 + 0.000823 * h_ft
    L_u = h_ft / k ** 1.2 * FT_M
    L_w = h_ft * FT_M
    if sigma is None:
        sigma_w = 0.1 * w20
        sigma_uv = sigma_w / k ** 0.4
    else:
        sigma_w = sigma_uv = sigma
    return L_u, L_u, L_w, sigma_uv, sigma_w


def _series_coeffs(n: int) -> tuple[float, ...]:
    """c_j = 1 / (j! (n + j)) of γ(n, y) = yⁿ Σ_j (-y)^j c_j."""
    return tuple(1.0 / (math.factorial(j) * (n + j)) for j in range(_SERIES_TERMS))


_C1, _C2, _C3 = _series_coeffs(1), _series_coeffs(2), _series_coeffs(3)


def _alternating(c: tuple[float, ...], y: float) -> float:
    """Σ_j (-y)^j c_j for the 11 coefficients c (Horner, unrolled for speed)."""
    return c[0] - y * (c[1] - y * (c[2] - y * (c[3] - y * (c[4] - y * (c[5] - y * (
        c[6] - y * (c[7] - y * (c[8] - y * (c[9] - y * c[10])))))))))


def _lower_gammas(y: float) -> tuple[float, float, float]:
    """γ(1, y), γ(2, y), γ(3, y): ∫₀^y sⁿ⁻¹ e^{-s} ds for n = 1, 2, 3, accurate for small y.

    Below ``_SERIES_BELOW`` the closed forms cancel (γ(3, y) ≈ y³/3 from terms of size 2y), so
    the power series is used: 11 terms leave a relative error below 0.2¹¹/11! ≈ 5e-16; above,
    the closed forms lose at most ~6 eps / y² ≈ 2e-14.
    """
    if y < _SERIES_BELOW:
        return y * _alternating(_C1, y), y * y * _alternating(_C2, y), y * y * y * _alternating(_C3, y)
    e = math.exp(-y)
    return 1.0 - e, 1.0 - e * (1.0 + y), 2.0 - e * (y * y + 2.0 * y + 2.0)


def first_order_coeffs(x: float) -> tuple[float, float]:
    """(a, b) of the exact unit-variance first-order step u ← a u + b n over x = dt/τ."""
    return math.exp(-x), math.sqrt(-math.expm1(-2.0 * x))


def second_order_coeffs(x: float) -> tuple[float, float, float, float, float]:
    """(e, x, l11, l21, l22): the exact unit-variance cascade step over x = dt/τ.

    e = e^{-x} (Φ = e [[1, 0], [x, 1]]); l.. the Cholesky factor of Q_d (module docstring).
    """
    g1, g2, g3 = _lower_gammas(2.0 * x)
    q11, q12, q22 = 0.5 * g1, 0.25 * g2, 0.125 * g3
    l11 = math.sqrt(q11)
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return math.exp(-x), x, l11, l21, l22


def second_order_update(x1, x2, c: tuple[float, float, float, float, float], n1, n2):
    """One step of the cascade with coefficients ``c`` and standard normals n1, n2.

    Plain arithmetic, so x1, x2, n1, n2 may be floats or arrays (vectorised tests).
    Returns the new (x1, x2); the output is y = √3 x1 + (1 - √3) x2.
    """
    e, x, l11, l21, l22 = c
    return e * x1 + l11 * n1, e * (x * x1 + x2) + l21 * n1 + l22 * n2


def _mean_wind_W(params: WindParams, h_m: float, c_az: float, s_az: float) -> tuple[float, float]:
    """Horizontal mean wind (x, y) in W [m/s] at height h_m."""
    h = h_m if h_m > params.h_min else params.h_min
    w = params.dryden_mean * (h / H_W20_M) ** params.P
    return w * c_az, w * s_az


class DrydenWind:
    """``dryden``: MIL-HDBK-1797 low-altitude turbulence on the mean wind (module docstring)."""

    def __init__(self, params: WindParams, seed: int | np.random.SeedSequence) -> None:
        self.p = params
        (self._rng,) = child_generators(seed, 1)
        self._areas = tuple(params.areas_B().tolist())
        self._c_az = math.cos(params.mean_azimuth)
        self._s_az = math.sin(params.mean_azimuth)
        n = self._rng.standard_normal(5)
        # stationary initial state: u ~ N(0, 1); (x1, x2) ~ N(0, [[1/2, 1/4], [1/4, 1/4]])
        self._u = float(n[0])
        self._v1 = math.sqrt(0.5) * float(n[1])
        self._v2 = 0.5 * self._v1 + math.sqrt(0.125) * float(n[2])
        self._w1 = math.sqrt(0.5) * float(n[3])
        self._w2 = 0.5 * self._w1 + math.sqrt(0.125) * float(n[4])
        self._t_last: float | None = None
        self.last_speed = 0.0
        self.last_azimuth = float(params.mean_azimuth)
        self._turb = (0.0, 0.0, 0.0)

    def update(self, t_s: float, pos_W: np.ndarray, vel_W: np.ndarray,
               R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the filters by t_s - (previous t_s) and return (F_B [N], w_W [m/s])."""
        p = self.p
        h = float(pos_W[2])
        mx, my = _mean_wind_W(p, h, self._c_az, self._s_az)
        L_u, L_v, L_w, sig_uv, sig_w = dryden_scales(h, p.dryden_mean, p.dryden_sigma)
        dt = 0.0 if self._t_last is None else t_s - self._t_last
        self._t_last = t_s
        if dt > 0.0:
            vx, vy, vz = vel_W.tolist()
            rx, ry = mx - vx, my - vy
            V = math.sqrt(rx * rx + ry * ry + vz * vz)
            V = V if V > p.dryden_min_airspeed else p.dryden_min_airspeed
            n0, n1, n2, n3, n4 = self._rng.standard_normal(5).tolist()
            a, b = first_order_coeffs(dt * V / L_u)
            self._u = a * self._u + b * n0
            cv, cw = second_order_coeffs(dt * V / L_v), second_order_coeffs(dt * V / L_w)
            self._v1, self._v2 = second_order_update(self._v1, self._v2, cv, n1, n2)
            self._w1, self._w2 = second_order_update(self._w1, self._w2, cw, n3, n4)
        u = sig_uv * self._u
        v = sig_uv * (_SQRT3 * self._v1 + (1.0 - _SQRT3) * self._v2)
        w = sig_w * (_SQRT3 * self._w1 + (1.0 - _SQRT3) * self._w2)
        self._turb = (u, v, w)
        c, s = self._c_az, self._s_az
        wx, wy = mx + c * u - s * v, my + s * u + c * v
        self.last_speed = math.sqrt(wx * wx + wy * wy + w * w)
        self.last_azimuth = math.atan2(wy, wx)
        wind_W = np.array([wx, wy, w])
        return drag_force_B(p.A, self._areas, wind_W, vel_W, R_WB), wind_W

    @property
    def last_turbulence(self) -> np.ndarray:
        """The turbulence (u, v, w) of the latest update [m/s] (u along the mean wind, w up)."""
        return np.array(self._turb)


class DiscreteGustWind:
    """``gust``: the mean wind plus discrete full 1 - cos gusts (module docstring)."""

    def __init__(self, params: WindParams, seed: int | np.random.SeedSequence) -> None:
        self.p = params
        self._areas = tuple(params.areas_B().tolist())
        self._c_az, self._s_az = math.cos(params.mean_azimuth), math.sin(params.mean_azimuth)
        self._c_g, self._s_g = math.cos(params.gust_azimuth), math.sin(params.gust_azimuth)
        self.last_speed = 0.0
        self.last_azimuth = float(params.mean_azimuth)

    def gust_speed(self, t_s: float) -> float:
        """The 1 - cos gust speed [m/s] at t_s."""
        p = self.p
        s = t_s - p.gust_start
        if s < 0.0:
            return 0.0
        if p.gust_period > 0.0:
            s -= math.floor(s / p.gust_period) * p.gust_period
        if s > p.gust_duration:
            return 0.0
        return 0.5 * p.gust_amplitude * (1.0 - math.cos(2.0 * math.pi * s / p.gust_duration))

    def update(self, t_s: float, pos_W: np.ndarray, vel_W: np.ndarray,
               R_WB: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (F_B [N], w_W [m/s])."""
        mx, my = _mean_wind_W(self.p, float(pos_W[2]), self._c_az, self._s_az)
        g = self.gust_speed(t_s)
        wind_W = np.array([mx + g * self._c_g, my + g * self._s_g, 0.0])
        self.last_speed = math.hypot(wind_W[0], wind_W[1])
        self.last_azimuth = math.atan2(wind_W[1], wind_W[0])
        return drag_force_B(self.p.A, self._areas, wind_W, vel_W, R_WB), wind_W
