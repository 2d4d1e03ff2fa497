"""A wrong IMU (a bias step) told from a bad aiding sensor (design.md §5.3).

The IMU drives the prediction, so a step in its bias shows only as the aiding sensors
disagreeing with the propagated state, every one of them at once and coherently, while they
agree with one another. PX4's EKF2 does this for the accelerometer (``bad_acc_bias``: two
independent sensors' innovations large and of the same sign, the accelerometer blamed, its
bias covariance reopened). Here each aiding sensor's innovations, normalised per axis by
``√S_ii``, are averaged with their signs over ``tau_s`` (an exponential mean ``m`` weighted by
the time between samples) beside a slow baseline of their mean square ``q`` (over ``base_s``,
learnt only while the axis agrees): a sensor *disagrees* on an axis when ``m² > ratio² ·
max(1, q)``, its signed mean past ``ratio`` times its own measured RMS (a bias pushes every
sample the same way; a sensor's white noise, at its model or ten times it, leaves the signed
mean near zero beside its RMS). Evidence begins only with samples the sensor's gate accepted
while its own consistency test (isolation.py) is quiet; once an axis disagrees on them (past
half the bound, ``arm_n`` accepted samples in a row: *armed*) the rejected samples that
follow count on that axis too, clipped to ``clip`` baseline RMS (a growing error goes on
adding). A sensor that jumps (rejected at once: a fix 1 m off, a magnetometer rotated 30°;
a stuck fix on a moving vehicle, rejected by its second or third sample) gives none; a mean
no longer fed is frozen and counts for ``fresh_s`` after its last sample; a sensor seen for
less than ``base_s`` is no witness yet.

* **gyro**: the magnetometer (attitude) and the fix (position, through the tilt and gravity)
  disagree together: a rate error rotates the state, which both see.
* **accel**: the fix disagrees past twice ``ratio`` (one witness, so a stronger one) while the
  magnetometer agrees with the attitude: the 3-axis field observes all three angles, so a
  rate error would show there first (the gyro's case); what moves the fix with the attitude
  right is an acceleration error. The barometer, where it disagrees too, must do so in the
  sign of the fix's vertical mean.

Either condition held for ``persist_s`` fires once (:attr:`fired`: part -> time_us); then the
test and the consistency counters of the aiding sensors are held for ``hold_s`` while the
bias is re-learnt (:meth:`holding`). ``onsets[part]`` is when its evidence began (the
estimator inflates the covariance by what a step could have done since). An accelerometer
shock (a step past :attr:`shock` between two samples: a touchdown) drops the evidence and
pauses the test for ``fresh_s``.

Pure and small: a few floats per sample.
"""

from __future__ import annotations

import math

__all__ = ["ImuBiasCheck", "SENSOR_DOF"]

SENSOR_DOF = {"fix": 3, "mag": 3, "baro": 1}


class _Evidence:
    __slots__ = ("m", "q", "t_us", "t0_us", "onset_us", "armed", "run")

    def __init__(self, dof: int):
        self.m = [0.0] * dof                # signed mean of the normalised innovation, per axis
        self.q = [1.0] * dof                # its mean square while the axis agrees: the baseline
        self.t_us: int | None = None
        self.t0_us: int | None = None        # the first sample (the baseline is learnt from it)
        self.onset_us: int | None = None     # when an axis began to disagree (None: none does)
        self.armed = [False] * dof          # per axis: its accepted samples disagree
        self.run = [0] * dof                # per axis: accepted samples in a row past the arming bound

    def drop(self) -> None:
        """The evidence is spent (or a shock's): the means restart, the baseline is kept."""
        self.m = [0.0] * len(self.m)
        self.armed = [False] * len(self.m)
        self.run = [0] * len(self.m)
        self.onset_us = None


class ImuBiasCheck:
    """The IMU bias-step test (module docstring).

    Parameters
    ----------
    tau_s : time constant of the signed mean [s] (EKF_IMU_BIAS_T).
    ratio : the signed mean of the normalised innovation past which an axis disagrees, in units
        of the sensor's measured RMS (at least its model's, 1) [-] (EKF_IMU_BIAS_R).
    persist_s : how long the condition must hold [s] (EKF_IMU_BIAS_P).
    hold_s : how long the test and the aiding sensors' consistency are held after it fires [s]
        (EKF_IMU_BIAS_H).
    fresh_s : how long a sensor's frozen mean still counts after its last sample [s].
    base_s : time constant of the baseline mean square, and how long a sensor must have been
        seen before it can witness [s].
    """

    #: the largest normalised innovation one sample adds, in baseline RMS (a gate's worth)
    clip = 5.0
    #: an accelerometer step between two samples past this on any axis is a shock (a touchdown:
    #: −42 then −60 m/s² on the stiff contact, design.md §5.3), not a bias: the evidence is
    #: dropped and the test paused for ``fresh_s`` [m/s²]
    shock = 10.0
    #: the accelerometer's one witness (the fix) must pass this times ``ratio``
    accel_factor = 2.0
    #: an axis is armed after ``arm_n`` accepted samples in a row past ``arm`` times its bound (a
    #: stuck fix on a moving vehicle is rejected by the second or third: no evidence)
    arm = 0.5
    arm_n = 3

    def __init__(self, tau_s: float = 0.1, ratio: float = 1.5, persist_s: float = 0.06,
                 hold_s: float = 3.0, fresh_s: float = 1.0, base_s: float = 2.0):
        if not (tau_s > 0.0 and ratio > 0.0 and persist_s >= 0.0 and hold_s >= 0.0
                and fresh_s > 0.0 and base_s > 0.0):
            raise ValueError("ImuBiasCheck: tau_s, ratio, fresh_s, base_s > 0, persist_s, hold_s >= 0 "
                             "required")
        self.tau_s, self.ratio, self.base_s = float(tau_s), float(ratio), float(base_s)
        self.persist_s, self.hold_s, self.fresh_s = float(persist_s), float(hold_s), float(fresh_s)
        self.fired: dict[str, int] = {}
        self.onsets: dict[str, int] = {}      # part -> when its evidence began (at the firing)
        self._ev = {k: _Evidence(n) for k, n in SENSOR_DOF.items()}
        self._since: dict[str, int | None] = {"gyro": None, "accel": None}
        self._hold_until_us: int | None = None
        self._paused_until_us: int | None = None
        self._dt, self._ab = 0.0, (0.0, 0.0)

    # --- inputs -------------------------------------------------------------------------------
    def observe(self, sensor: str, t_us: int, y, s_diag, accepted: bool, quiet: bool = True) -> None:
        """One sample of ``sensor`` (fix, mag, baro): its innovation ``y`` and ``S``'s diagonal
        (per axis) at ``t_us``; ``accepted`` by its gate; ``quiet``: its own consistency test has
        not tripped (otherwise the sample gives no evidence, the mean is kept). A rejected
        sample counts, clipped to ``clip`` baseline RMS, only on an axis whose accepted samples
        already disagree (armed): a sensor that jumps gives no evidence, a growing error keeps
        adding."""
        ev = self._ev[sensor]
        if not quiet or not (accepted or ev.onset_us is not None):
            return
        isfinite = math.isfinite
        for si, yi in zip(s_diag, y):
            if not (si > 0.0 and isfinite(si) and isfinite(yi)):
                return
        dt = 0.0 if ev.t_us is None else (t_us - ev.t_us) * 1e-6
        ev.t_us = int(t_us)
        if ev.t0_us is None:
            ev.t0_us = int(t_us)
        if dt != self._dt:                    # the weights of a sample period (cached: it rarely changes)
            self._dt = dt
            self._ab = ((1.0 - math.exp(-dt / self.tau_s), 1.0 - math.exp(-dt / self.base_s))
                        if dt > 0.0 else (0.0, 0.0))
        a, b = self._ab
        m, q, armed, run = ev.m, ev.q, ev.armed, ev.run
        arm_bound, clip, arm_n = self.arm * self.ratio, self.clip, self.arm_n
        big = False
        for i in range(len(m)):
            if not (accepted or armed[i]):
                continue                      # this axis did not disagree while accepted: no evidence
            qi = q[i]
            rms = math.sqrt(qi) if qi > 1.0 else 1.0
            z = y[i] / math.sqrt(s_diag[i])
            lim = clip * rms
            z = lim if z > lim else -lim if z < -lim else z
            mi = m[i] + a * (z - m[i])
            m[i] = mi
            if not armed[i]:
                q[i] = qi + b * (z * z - qi)  # the baseline: learnt while the axis agrees
            if accepted:
                run[i] = run[i] + 1 if abs(mi) > arm_bound * rms else 0
                armed[i] = run[i] >= arm_n
            big = big or armed[i]
        if not big:
            ev.onset_us = None
        elif ev.onset_us is None:
            ev.onset_us = int(t_us)

    def disagrees(self, sensor: str, t_us: int, axes=None, ratio: float | None = None) -> int:
        """The sign (+1 / −1) of ``sensor``'s disagreement on the first of ``axes`` (all by
        default) whose signed mean is past ``ratio`` (``self.ratio`` by default) times its
        baseline RMS (at least 1), 0 if none, if its evidence is stale, or if the sensor has not
        been seen for ``base_s`` yet (its baseline unknown)."""
        ratio = self.ratio if ratio is None else ratio
        ev = self._ev[sensor]
        if (ev.t_us is None or (t_us - ev.t_us) * 1e-6 > self.fresh_s
                or (t_us - ev.t0_us) * 1e-6 < self.base_s):
            return 0
        for i in (range(len(ev.m)) if axes is None else axes):
            m, q = ev.m[i], ev.q[i]
            if m * m > ratio * ratio * (q if q > 1.0 else 1.0):
                return 1 if m > 0.0 else -1
        return 0

    def update(self, t_us: int) -> str | None:
        """Evaluate the test at ``t_us`` (after the step's samples); the part newly found wrong
        (``gyro`` or ``accel``), else None."""
        if self.holding(t_us) or (self._paused_until_us is not None and t_us < self._paused_until_us):
            return None
        if self._ev["fix"].onset_us is None:  # both parts need the fix to disagree (armed): none does
            self._since["gyro"] = self._since["accel"] = None
            return None
        mag = self.disagrees("mag", t_us)
        fix = self.disagrees("fix", t_us)
        baro = self.disagrees("baro", t_us)
        up = self._ev["fix"].m[2]
        cond = {"gyro": mag != 0 and fix != 0,
                "accel": mag == 0 and (baro == 0 or baro * up > 0.0)
                and self.disagrees("fix", t_us, None, self.accel_factor * self.ratio) != 0}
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
                    ev.drop()
                return part
        return None

    def shock_seen(self, t_us: int) -> None:
        """An accelerometer shock at ``t_us`` (:attr:`shock`): what the aiding sensors say for
        ``fresh_s`` from now is the shock's aliasing, not a bias; the evidence is dropped."""
        for ev in self._ev.values():
            ev.drop()
        self._since = {"gyro": None, "accel": None}
        self._paused_until_us = int(t_us + self.fresh_s * 1e6)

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
