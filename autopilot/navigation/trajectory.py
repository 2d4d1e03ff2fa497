"""Reference trajectories: each case a function of time with analytic derivatives (design.md §7).

Every case gives a :class:`autopilot.model.datatypes.Reference`: position, velocity, acceleration
(W frame) and θ, ψ with their first two derivatives, relative to a hover point ``origin_W``
(W frame, z up, so ``origin_W[2]`` is the hover height h).

Cases (``make_trajectory(name, ...)``):

* ``paper`` — paper Eq. 43 (design.md §7): x = 10 sin(0.1t), y = 2 cos(0.1t) + 2, z = sin(0.1t),
  ψ = sin(0.05t), θ = 0.3 sin(0.1t), 150 s. Note y(0) = 4: the path starts 4 m to the side
  of the origin (``reference(0).pos_W`` is the start point).
* ``hover`` — hold the origin.
* ``sidestep`` — a minimum-jerk (5th-order) lateral step of ``distance_m`` over
  ``move_s``, starting at ``start_s``, then hold.
* ``pitch-hover`` — position held; θ ramps by minimum jerk to ``theta_target_rad`` over
  ``move_s`` from ``start_s`` and holds. |θ_target| is capped to ``tilt_max − margin``
  (holding θ in place needs a tilt of about −θ, design.md §3.1; the default 7° margin gives 83°,
  the largest pitch measured to hold on the full plant with the default limits).
* ``climb-descent`` — minimum-jerk climb of ``distance_m``, hold ``hold_s``, descend back.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from autopilot.model.datatypes import Reference

__all__ = ["Trajectory", "make_trajectory", "min_jerk", "CASES"]

CASES = ("paper", "hover", "sidestep", "pitch-hover", "climb-descent")


def min_jerk(t: float, t0: float, T: float) -> tuple[float, float, float]:
    """Minimum-jerk blend s(t) from 0 to 1 over [t0, t0 + T] and its first two derivatives.

    s = 10τ³ − 15τ⁴ + 6τ⁵, τ = (t − t0)/T clipped to [0, 1]; ṡ, s̈ are zero outside.
    """
    if T <= 0:
        raise ValueError(f"min_jerk duration must be > 0, got {T}")
    tau = (t - t0) / T
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    s = t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2)
    sd = 30.0 * t2 * (1.0 - tau) ** 2 / T
    sdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
    return s, sd, sdd


@dataclass(frozen=True)
class Trajectory:
    """A reference case: ``reference(t_s)`` for 0 ≤ t_s ≤ ``duration_s``.

    name : the case name; duration_s : its length [s]; fn : t → Reference.
    """

    name: str
    duration_s: float
    fn: Callable[[float], Reference]

    def reference(self, t_s: float) -> Reference:
        """The reference at time ``t_s`` [s] since the start of the case."""
        return self.fn(float(t_s))


def _ref(o, p, v, a, th=(0.0, 0.0, 0.0), ps=(0.0, 0.0, 0.0)) -> Reference:
    return Reference(pos_W=np.array((o[0] + p[0], o[1] + p[1], o[2] + p[2])), vel_W=np.array(v),
                     acc_W=np.array(a), theta=th[0], theta_dot=th[1], theta_ddot=th[2],
                     psi=ps[0], psi_dot=ps[1], psi_ddot=ps[2])


def make_trajectory(name: str, origin_W, *, duration_s: float | None = None, distance_m: float = 2.0,
                    start_s: float = 2.0, move_s: float = 5.0, hold_s: float = 5.0,
                    theta_target_rad: float = 0.8, tilt_max_rad: float = math.pi / 2,
                    tilt_margin_rad: float = math.radians(7.0)) -> Trajectory:
    """Build a reference case (see the module docstring).

    Parameters
    ----------
    name : one of :data:`CASES`.
    origin_W : (3,) hover point [m] (W frame, z up).
    duration_s : length [s]; default 150 for ``paper``, else the manoeuvre plus 10 s.
    distance_m : sidestep (+y) or climb (+z) distance [m].
    start_s, move_s, hold_s : manoeuvre start, duration and (climb-descent) hold [s].
    theta_target_rad : pitch-hover target [rad]; capped to tilt_max_rad − tilt_margin_rad.
    """
    o = tuple(float(v) for v in np.asarray(origin_W, dtype=float).reshape(3))
    zero = (0.0, 0.0, 0.0)
    if name == "paper":
        def fn(t: float) -> Reference:
            s1, c1 = math.sin(0.1 * t), math.cos(0.1 * t)
            s5, c5 = math.sin(0.05 * t), math.cos(0.05 * t)
            return _ref(o, (10 * s1, 2 * c1 + 2, s1), (c1, -0.2 * s1, 0.1 * c1),
                        (-0.1 * s1, -0.02 * c1, -0.01 * s1),
                        th=(0.3 * s1, 0.03 * c1, -0.003 * s1), ps=(s5, 0.05 * c5, -0.0025 * s5))
        return Trajectory(name, 150.0 if duration_s is None else duration_s, fn)
    if name == "hover":
        return Trajectory(name, 60.0 if duration_s is None else duration_s,
                          lambda t: _ref(o, zero, zero, zero))
    if name == "sidestep":
        def fn(t: float) -> Reference:
            s, sd, sdd = min_jerk(t, start_s, move_s)
            d = distance_m
            return _ref(o, (0.0, d * s, 0.0), (0.0, d * sd, 0.0), (0.0, d * sdd, 0.0))
        return Trajectory(name, start_s + move_s + 10.0 if duration_s is None else duration_s, fn)
    if name == "pitch-hover":
        cap = max(0.0, tilt_max_rad - tilt_margin_rad)
        th = max(-cap, min(cap, theta_target_rad))

        def fn(t: float) -> Reference:
            s, sd, sdd = min_jerk(t, start_s, move_s)
            return _ref(o, zero, zero, zero, th=(th * s, th * sd, th * sdd))
        return Trajectory(name, start_s + move_s + 10.0 if duration_s is None else duration_s, fn)
    if name == "climb-descent":
        t_down = start_s + move_s + hold_s

        def fn(t: float) -> Reference:
            s1, sd1, sdd1 = min_jerk(t, start_s, move_s)
            s2, sd2, sdd2 = min_jerk(t, t_down, move_s)
            d = distance_m
            return _ref(o, (0.0, 0.0, d * (s1 - s2)), (0.0, 0.0, d * (sd1 - sd2)),
                        (0.0, 0.0, d * (sdd1 - sdd2)))
        return Trajectory(name, t_down + move_s + 5.0 if duration_s is None else duration_s, fn)
    raise ValueError(f"unknown trajectory {name!r}; expected one of {CASES}")
