"""A wrong IMU (a bias step) told from a bad aiding sensor (design.md §5.3).

The IMU drives the prediction, so a step in its bias shows only as the aiding sensors
disagreeing with the propagated state, every one of them at once and coherently, while they
agree with one another. PX4's EKF2 does this for the accelerometer (``bad_acc_bias``: two
independent sensors' innovations large and of the same sign, the accelerometer blamed, its
bias covariance reopened). Here each aiding sensor's innovations, normalised per axis by
``√S_ii``, are averaged with their signs over ``tau_s`` (an exponential mean ``m`` weighted by
the time between samples) beside the mean square ``q``: a sensor *disagrees* on an axis when
``|m| > ratio`` and the error is coherent, ``m² > coherence · q`` (a bias pushes every sample the
same way; a noisy sensor's signed mean stays small beside its power). Evidence begins only
with samples the sensor's gate accepted while its own consistency test (isolation.py) is
quiet; once an axis disagrees on them (past half ``ratio``: *armed*) the rejected samples that
follow count on that axis too, clipped to ``clip`` σ (a growing error goes on adding). A
sensor that jumps (rejected at once: a fix 1 m off, a magnetometer rotated 30°), or is
noisier than its model, gives none; a mean no longer fed is frozen and counts for ``fresh_s``
after its last sample.

* **gyro**: the magnetometer (attitude) and the fix (position, through the tilt and gravity)
  disagree together: a rate error rotates the state, which both see.
* **accel**: the fix disagrees vertically past twice ``ratio`` (a tilt error gives a vertical
  acceleration error of second order only: no gyro error explains it; one witness, so a
  stronger one) while the magnetometer agrees with the attitude; the barometer, where it
  disagrees too, in the same sign.

Either condition held for ``persist_s`` fires once (:attr:`fired`: part -> time_us); then the
test and the consistency counters of the aiding sensors are held for ``hold_s`` while the
bias is re-learnt (:meth:`holding`). ``onsets[part]`` is when its evidence began (the
estimator inflates the covariance by what a step could have done since).

Pure and small: a few floats per sample.
"""

from __future__ import annotations

import math

__all__ = ["ImuBiasCheck", "SENSOR_DOF"]

SENSOR_DOF = {"fix": 3, "mag": 3, "baro": 1}


class _Evidence:
    __slots__ = ("m", "q", "t_us", "onset_us", "armed")

    def __init__(self, dof: int):
        self.m = [0.0] * dof
        self.q = [1.0] * dof
        self.t_us: int | None = None
        self.onset_us: int | None = None     # when an axis began to disagree (None: none does)
        self.armed = [False] * dof          # per axis: its accepted samples disagree


class ImuBiasCheck:
    """The IMU bias-step test (module docstring).

    Parameters
    ----------
    tau_s : time constant of the signed mean and mean square [s] (EKF_IMU_BIAS_T).
    ratio : the signed mean of the normalised innovation past which an axis disagrees [σ]
        (EKF_IMU_BIAS_R).
    coherence : ``m² > coherence · q`` for the disagreement to count (a bias, not noise) [-].
    persist_s : how long the condition must hold [s] (EKF_IMU_BIAS_P).
    hold_s : how long the test and the aiding sensors' consistency are held after it fires [s]
        (EKF_IMU_BIAS_H).
    fresh_s : how long a sensor's frozen mean still counts after its last sample [s].
    clip : the largest normalised innovation one sample adds [σ] (a gate's worth).
    """

    clip = 5.0

    def __init__(self, tau_s: float = 0.1, ratio: float = 1.5, coherence: float = 0.5,
                 persist_s: float = 0.06, hold_s: float = 3.0, fresh_s: float = 1.0):
        if not (tau_s > 0.0 and ratio > 0.0 and 0.0 < coherence <= 1.0 and persist_s >= 0.0
                and hold_s >= 0.0 and fresh_s > 0.0):
            raise ValueError("ImuBiasCheck: tau_s, ratio, fresh_s > 0, 0 < coherence <= 1, "
                             "persist_s, hold_s >= 0 required")
        self.tau_s, self.ratio, self.coherence = float(tau_s), float(ratio), float(coherence)
        self.persist_s, self.hold_s, self.fresh_s = float(persist_s), float(hold_s), float(fresh_s)
        self.fired: dict[str, int] = {}
        self.onsets: dict[str, int] = {}      # part -> when its evidence began (at the firing)
        self._ev = {k: _Evidence(n) for k, n in SENSOR_DOF.items()}
        self._since: dict[str, int | None] = {"gyro": None, "accel": None}
        self._hold_until_us: int | None = None

    # --- inputs -------------------------------------------------------------------------------
    def observe(self, sensor: str, t_us: int, y, s_diag, accepted: bool, quiet: bool = True) -> None:
        """One sample of ``sensor`` (fix, mag, baro): its innovation ``y`` and ``S``'s diagonal
        (per axis) at ``t_us``; ``accepted`` by its gate; ``quiet``: its own consistency test has
        not tripped (otherwise the sample gives no evidence, the mean is kept). A rejected
        sample counts, clipped to ``clip`` σ, only once accepted ones have begun to disagree
        (:attr:`onset`): a sensor that jumps gives no evidence, a growing error keeps adding."""
        ev = self._ev[sensor]
        if not quiet or not (accepted or ev.onset_us is not None):
            return
        half = 0.5 * self.ratio
        dt = 0.0 if ev.t_us is None else (t_us - ev.t_us) * 1e-6
        ev.t_us = int(t_us)
        a = 1.0 - math.exp(-dt / self.tau_s) if dt > 0.0 else 0.0
        for i in range(len(ev.m)):
            if not (s_diag[i] > 0.0 and math.isfinite(s_diag[i]) and math.isfinite(y[i])):
                return
        big = False
        for i in range(len(ev.m)):
            if not (accepted or ev.armed[i]):
                continue                      # this axis did not disagree while accepted: no evidence
            z = y[i] / math.sqrt(s_diag[i])
            z = self.clip if z > self.clip else -self.clip if z < -self.clip else z
            ev.m[i] += a * (z - ev.m[i])
            ev.q[i] += a * (z * z - ev.q[i])
            if accepted:
                ev.armed[i] = abs(ev.m[i]) > half
            big = big or ev.armed[i]
        if not big:
            ev.onset_us = None
        elif ev.onset_us is None:
            ev.onset_us = int(t_us)

    def disagrees(self, sensor: str, t_us: int, axes=None, ratio: float | None = None) -> int:
        """The sign (+1 / −1) of ``sensor``'s coherent disagreement on the first of ``axes``
        (all by default) that disagrees past ``ratio`` (``self.ratio`` by default), 0 if none (or
        its evidence is stale)."""
        ratio = self.ratio if ratio is None else ratio
        ev = self._ev[sensor]
        if ev.t_us is None or (t_us - ev.t_us) * 1e-6 > self.fresh_s:
            return 0
        for i in (range(len(ev.m)) if axes is None else axes):
            m = ev.m[i]
            if abs(m) > ratio and m * m > self.coherence * ev.q[i]:
                return 1 if m > 0.0 else -1
        return 0

    def update(self, t_us: int) -> str | None:
        """Evaluate the test at ``t_us`` (after the step's samples); the part newly found wrong
        (``gyro`` or ``accel``), else None."""
        if self.holding(t_us):
            return None
        mag = self.disagrees("mag", t_us)
        fix = self.disagrees("fix", t_us)
        fix_z = self.disagrees("fix", t_us, (2,))
        baro = self.disagrees("baro", t_us)
        cond = {"gyro": mag != 0 and fix != 0,
                "accel": fix_z != 0 and mag == 0 and baro in (0, fix_z)
                and self.disagrees("fix", t_us, (2,), 2.0 * self.ratio) != 0}
        for part in ("gyro", "accel"):
            if part in self.fired or not cond[part]:
                self._since[part] = None
                continue
            if self._since[part] is None:
                self._since[part] = int(t_us)
            if (t_us - self._since[part]) * 1e-6 >= self.persist_s:
                self.fired[part] = int(t_us)
                self.onsets[part] = self.onset(part, t_us)
                self._hold_until_us = int(t_us + self.hold_s * 1e6)
                self._since = {"gyro": None, "accel": None}
                for ev in self._ev.values():     # the evidence is spent: what follows is the re-learning
                    ev.m = [0.0] * len(ev.m)
                    ev.q = [1.0] * len(ev.q)
                    ev.armed = [False] * len(ev.m)
                    ev.onset_us = None
                return part
        return None

    # --- state --------------------------------------------------------------------------------
    def holding(self, t_us: int) -> bool:
        """Within ``hold_s`` of a detection: the bias is being re-learnt."""
        return self._hold_until_us is not None and t_us < self._hold_until_us

    def onset(self, part: str, t_us: int) -> int:
        """When the evidence for ``part`` began (the earliest of its sensors' onsets), at most
        ``t_us``."""
        names = ("mag", "fix") if part == "gyro" else ("fix",)
        ts = [self._ev[n].onset_us for n in names if self._ev[n].onset_us is not None]
        return min(ts + [int(t_us)])
