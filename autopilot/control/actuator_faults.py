"""Actuator failure detection from the ESC and servo telemetry (design.md §5.4).

What a healthy actuator cannot do, whatever its time constant: a first-order rotor or a
rate-limited servo always moves toward the command it holds (ω̇ = (c − ω)/τ; a τ four times
the model's only slows it down). So, per actuator i of ``(ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)``, with the
command c held over the step (sent at k − 1) and the measurement m at k:

* **stuck**: for ``n_stuck`` steps in a row the measurement is ``thr_i`` or more from the command
  and moves less than ``eps_i`` per step (a healthy one moves by at least
  thr_i (1 − e^(−dt/4τ)): 0.57 rad/s for a main rotor whose τ is four times the model's, twice
  ``eps_i``; eight times it at the model's τ);
* **off** (a rotor): for ``n_away`` steps in a row it is ``thr_i`` or more from the command and
  moves *away* from it by more than ``eps_i`` (spinning down while commanded up).

* **wrong** or **slow** (the modelled response): from the measured step the target the
  actuator really went toward, T = m_prev + (m − m_prev) / g with g = 1 − e^(−dt/τ) the model's
  one-step gain (steps where a servo is at its rate limit are skipped). A healthy actuator has
  T = c within noise; for ``n_model`` steps in a row |T − c| ≥ 5 thr_i fails it, classified by
  the better of two fits over those steps: ``wrong`` T = k c (a rotor; k the gain it really has)
  or T = c + b (a tilt or pitch; b its offset), ``slow`` T = m_prev + ρ (c − m_prev) with
  ρ < ``rho_slow`` (its time constant more than about 5.6 times the model's; ρ is 0.28 at four
  times, which is no failure). The fit's k or b is kept (:attr:`ActuatorFaultDetector.correction`)
  so the flight core can command the wrong actuator to where it is wanted. A rotor the off test
  finds still heading for more than half its command (T > c / 2) is ``wrong``, not off.

* **slow** also from the **response ratio** of a tilt or a pitch (most of a slow tilt's error
  stays below the model test's 5 thr, and a slow servo's steps are rarely rate limited): the
  modelled step p = s(m_prev, c) − m_prev of the exact rate-limited servo law
  (:func:`autopilot.control.actuator_model.servo_step`, the pitch clipped to its range) against
  the measured step Δm, in exponentially forgotten sums over ``ratio_horizon_s``::

      S_mp ← λ S_mp + Δm p,   S_pp ← λ S_pp + p²,   ρ̂ = S_mp / S_pp,   λ = 1 − dt / T_r

  A healthy servo has ρ̂ = 1 (the plant's own law; a τ four times the model's gives ρ̂ ≈ 0.27,
  ten times ≈ 0.11), and noise on the measurement raises it on average (it enters Δm and p with
  the same sign; over a short horizon it scatters it: τ × 4 with 0.002 rad of noise dips to
  0.13, where the model test above already calls it wrong). Once S_pp ≥ ``n_model`` (2 g thr_i)²
  (the servo asked to move, not noise), ``n_model`` steps in a row with ρ̂ < ``rho_ratio`` (0.15:
  τ more than about 7.5 times the model's) fail it as slow; ρ̂ g is its one-step gain, so the
  identified time constant is τ̂ = −dt / ln(1 − ρ̂ g) (:attr:`ActuatorFaultDetector.tau_slow`).

Thresholds: ``thr`` 0.1 % of a rotor's range (7 rad/s main, 30 rad/s tail), 0.5 % of a tilt's
or a pitch's (0.008 rad tilt); ``eps`` 0.3 rad/s for the rotors (the telemetry's 1 rpm is
0.1 rad/s) and 1e-4 rad for the tilts and pitches; windows of 5 steps (stuck and off).
Without a fresh measurement the windows restart. Noise on the telemetry can hide a stuck
actuator (it looks like it moves); it fakes a dead one only if it exceeds ``eps`` against the
command five steps in a row. Pure: values in, the new failures out.
"""

from __future__ import annotations

import math

from autopilot.control.actuator_model import servo_step
from autopilot.model.airframe import Airframe

__all__ = ["ActuatorFaultDetector", "ACTUATOR_UNITS"]

#: (unit, instance) of each index of ``(ω1, ω2, ω3, α1, α3, δβ1, δβ2, δβ3)``.
ACTUATOR_UNITS = (("motor", 1), ("motor", 2), ("motor", 3), ("servo", 1), ("servo", 3),
                  ("blade", 1), ("blade", 2), ("blade", 3))


class ActuatorFaultDetector:
    """Stuck, dead, wrong and slow actuators, from the commands and the telemetry (module docstring).

    Parameters
    ----------
    airframe : limits (the thresholds are fractions of the ranges).
    n_stuck, n_away, n_model : consecutive steps of the stuck, off and model tests.
    frac, frac_servo : the far-from-command threshold as a fraction of each rotor's speed range and
        of each tilt's and pitch's range [-].
    dt : the step [s]; rho_slow : the slow bound of the response ratio ρ [-].
    ratio_horizon_s : the forgetting horizon T_r of the tilts' and pitches' response ratio [s];
        rho_ratio : its slow bound on ρ̂ [-].
    """

    def __init__(self, airframe: Airframe, n_stuck: int = 5, n_away: int = 5, frac: float = 0.001,
                 frac_servo: float = 0.005, dt: float = 0.01, n_model: int = 10, rho_slow: float = 0.2,
                 ratio_horizon_s: float = 0.5, rho_ratio: float = 0.15):
        wm, wt, tm = airframe.omega_main_max, airframe.omega_tail_max, airframe.tilt_max
        bm = airframe.pitch_max_main - airframe.pitch_min_main
        bt = airframe.pitch_max_tail - airframe.pitch_min_tail
        fs = frac_servo
        self.thr = (frac * wm, frac * wt, frac * wm, fs * tm, fs * tm, fs * bm, fs * bt, fs * bm)
        self.eps = (0.3, 0.3, 0.3, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4)
        self.n = len(self.thr)
        self.n_stuck, self.n_away = int(n_stuck), int(n_away)
        self.n_model, self.rho_slow = int(n_model), float(rho_slow)
        taus = (airframe.motor_tau,) * 3 + (airframe.servo_tau,) * 2 + (airframe.pitch_tau,) * 3
        self.gain = tuple(1.0 - math.exp(-dt / t) for t in taus)
        rates = (math.inf,) * 3 + (airframe.servo_rate_max,) * 2 + (airframe.pitch_rate_max,) * 3
        self.move_max = tuple(0.95 * r * dt for r in rates)   # a larger step is rate limited
        self.dt = float(dt)
        self._law = tuple((t, r, math.exp(-dt / t)) for t, r in zip(taus, rates))
        b_m, b_t = airframe.blade_main, airframe.blade_tail
        lo_m, hi_m = b_m.pitch_min - b_m.theta0, b_m.pitch_max - b_m.theta0
        lo_t, hi_t = b_t.pitch_min - b_t.theta0, b_t.pitch_max - b_t.theta0
        self._range = ((-tm, tm), (-tm, tm), (lo_m, hi_m), (lo_t, hi_t), (lo_m, hi_m))   # indices 3..7
        self._lam = 1.0 - dt / float(ratio_horizon_s)
        self.rho_ratio = float(rho_ratio)
        self._min_spp = tuple(self.n_model * (2.0 * g * t) ** 2 for g, t in zip(self.gain, self.thr))
        #: a slow tilt's or pitch's identified time constant τ̂ [s] (the response ratio's)
        self.tau_slow: dict[int, float] = {}
        self.failed: dict[int, str] = {}        # index -> "stuck" | "off" | "wrong" | "slow"
        #: a wrong actuator's fitted gain k (a rotor) or offset b (a tilt, a pitch)
        self.correction: dict[int, float] = {}
        self.reset()

    def reset(self) -> None:
        """Forget the windows (not the failures)."""
        self._prev: list[float] | None = None
        self._stuck = [0] * 8
        self._away = [0] * 8
        self._model: list[list[tuple[float, float, float]]] = [[] for _ in range(8)]
        self._smp = [0.0] * 8
        self._spp = [0.0] * 8
        self._ratio_n = [0] * 8

    def update(self, cmd_prev, meas) -> list[tuple[int, str]]:
        """One step: ``cmd_prev`` (5,) or (8,) the physical command held over the step [rad/s,
        rad] (the blade pitches as offsets from β0), ``meas`` the measured state at its end, as
        long (None: no fresh measurement). Returns the
        actuators found failed at this step, ``(index, type)``."""
        if meas is None or cmd_prev is None:
            self.reset()
            return []
        m = [float(v) for v in meas]
        c = [float(v) for v in cmd_prev]
        prev, self._prev = self._prev, m
        if prev is None or not all(map(math.isfinite, m + c)):
            return []
        new = []
        for i in range(min(len(m), len(c), self.n)):
            if i in self.failed:
                continue
            err = c[i] - prev[i]
            move = m[i] - prev[i]
            far = abs(c[i] - m[i]) >= self.thr[i] and abs(err) >= self.thr[i]
            self._stuck[i] = self._stuck[i] + 1 if far and abs(move) < self.eps[i] else 0
            away = far and abs(move) > self.eps[i] and (move > 0.0) != (err > 0.0)
            self._away[i] = self._away[i] + 1 if away and i < 3 else 0
            target = prev[i] + move / self.gain[i]     # where it is really heading
            win = self._model[i]
            if abs(move) < self.move_max[i]:
                if abs(target - c[i]) >= 5.0 * self.thr[i]:
                    win.append((target, c[i], prev[i]))
                else:
                    win.clear()
            ratio_slow = i >= 3 and self._ratio_slow(i, prev[i], c[i], move)
            kind = None
            if self._stuck[i] >= self.n_stuck:
                kind = "stuck"
            elif self._away[i] >= self.n_away:
                kind = "wrong" if abs(target) > 0.5 * abs(c[i]) and target * c[i] > 0.0 else "off"
                if kind == "wrong":
                    self.correction[i] = target / c[i]
            elif len(win) >= self.n_model:
                kind = self._classify(i, win)
                win.clear()
            if kind is None and ratio_slow:
                kind = "slow"
            if kind is not None:
                self.failed[i] = kind
                new.append((i, kind))
        return new

    def _ratio_slow(self, i: int, prev: float, c: float, move: float) -> bool:
        """The response-ratio test of a tilt or a pitch (module docstring): True when it fails it
        as slow at this step (τ̂ kept in :attr:`tau_slow`)."""
        tau, rate, dec = self._law[i]
        lo, hi = self._range[i - 3]
        p = min(max(servo_step(prev, c, self.dt, tau, rate, dec), lo), hi) - prev
        lam = self._lam
        self._smp[i] = smp = lam * self._smp[i] + move * p
        self._spp[i] = spp = lam * self._spp[i] + p * p
        if spp < self._min_spp[i]:
            self._ratio_n[i] = 0
            return False
        rho = smp / spp
        self._ratio_n[i] = self._ratio_n[i] + 1 if rho < self.rho_ratio else 0
        if self._ratio_n[i] < self.n_model:
            return False
        a = 1.0 - max(rho, 0.0) * self.gain[i]
        self.tau_slow[i] = -self.dt / math.log(a) if 0.0 < a < 1.0 else math.inf
        return True

    def _classify(self, i: int, win) -> str | None:
        """wrong, slow or None (neither fits: no failure) from the model test's window."""
        if i < 3:    # a rotor: T = k c
            scc = sum(cc * cc for _, cc, _ in win)
            k = sum(t * cc for t, cc, _ in win) / scc if scc > 0.0 else 1.0
            r_wrong = sum((t - k * cc) ** 2 for t, cc, _ in win)
            fit = k
        else:        # a tilt or a pitch: T = c + b
            b = sum(t - cc for t, cc, _ in win) / len(win)
            r_wrong = sum((t - cc - b) ** 2 for t, cc, _ in win)
            fit = b
        sdd = sum((cc - p) ** 2 for _, cc, p in win)
        rho = sum((t - p) * (cc - p) for t, cc, p in win) / sdd if sdd > 0.0 else 1.0
        r_slow = sum((t - p - rho * (cc - p)) ** 2 for t, cc, p in win)
        if r_slow < r_wrong:
            return "slow" if rho < self.rho_slow else None
        if i < 3 and not 0.2 < fit < 5.0:
            return None
        self.correction[i] = fit
        return "wrong"
