"""IMU plausibility: a gyro or accelerometer that is stuck or reads garbage (design.md §5.3).

The IMU drives the estimator's prediction, so no innovation test can judge it: a wrong rate or
specific force is integrated, not compared. What a real vehicle can still check is the signal
itself, per part (gyro, accelerometer), with persistence, as PX4's sensor voting does:

* **stuck**: the same 3-vector, bit for bit, ``n_stuck`` fresh samples in a row while flying (a real
  sensor's noise never repeats a sample exactly; on the ground a noiseless simulation may);
* **garbage**: a sample-to-sample step beyond ``gyro_jump`` [rad/s] or ``accel_jump`` [m/s²]
  on any axis (at 100 Hz, 300 rad/s² and 3000 m/s³: far beyond what the airframe can do),
  ``n_jump`` times within a leaky count (+1 per jump, −``leak`` per plausible sample);
* **slow**: samples missing (non-finite: dropped) while flying, ``n_lost`` within a leaky count
  (+1 per lost sample, −``leak_lost`` per good one): a part that delivers one sample in five
  trips it after 13 samples; one lost sample in ten never does.

The flight core takes ``n_stuck``, the jump bounds and ``n_jump`` from EKF_IMU_STK_N,
EKF_IMU_GJMP, EKF_IMU_AJMP and EKF_IMU_JMP_N, applied when set (:meth:`configure`).
``n_jump`` 6: a touchdown's shock on the stiff contact gives a few steps past 30 m/s² (a count
of up to 3.6 over a bounce, measured on UDP landings), garbage about 0.87 of its samples (the
count grows 0.84 per sample: found after 7.6 samples on average, 13 at the 99th percentile).
``leak`` stays a constant: with ``n_jump`` it sets the density of steps the test calls garbage,
and one knob for that is enough.

Once a part fails it stays failed (``failed``: part -> (cause, time_us)); the flight core then
feeds the estimator that part as lost (non-finite), so a wrong estimate is never flown on: the
IMU starves and the vehicle terminates as when the IMU goes silent. Reading only: a nominal
flight is unchanged bit for bit.
"""

from __future__ import annotations

import math

__all__ = ["ImuPlausibility"]


class ImuPlausibility:
    """Stuck and garbage tests of the gyro and the accelerometer (module docstring)."""

    def __init__(self, n_stuck: int = 20, gyro_jump: float = 3.0, accel_jump: float = 30.0,
                 n_jump: float = 6.0, leak: float = 0.2, n_lost: float = 10.0, leak_lost: float = 0.25):
        if leak < 0.0 or n_lost <= 0.0 or leak_lost < 0.0:
            raise ValueError("ImuPlausibility: the leaks must not be negative, n_lost positive")
        self.leak = float(leak)
        self.n_lost, self.leak_lost = float(n_lost), float(leak_lost)
        self.configure(n_stuck, gyro_jump, accel_jump, n_jump)
        self.failed: dict[str, tuple[str, int]] = {}
        self.reset()

    def configure(self, n_stuck: int, gyro_jump: float, accel_jump: float, n_jump: float) -> None:
        """New settings, the test's state kept (a parameter set in flight applies at once);
        ValueError (nothing changed) unless n_stuck >= 2 and the bounds and count are positive."""
        if not (n_stuck >= 2 and gyro_jump > 0.0 and accel_jump > 0.0 and n_jump > 0.0):
            raise ValueError("ImuPlausibility: n_stuck >= 2 and positive jump bounds and counts required")
        self.n_stuck, self.n_jump = int(n_stuck), float(n_jump)
        self._jump = {"gyro": float(gyro_jump), "accel": float(accel_jump)}

    def reset(self) -> None:
        self.failed.clear()
        self._last: dict[str, tuple[float, float, float] | None] = {"gyro": None, "accel": None}
        self._same = {"gyro": 0, "accel": 0}
        self._jumps = {"gyro": 0.0, "accel": 0.0}
        self._lost = {"gyro": 0.0, "accel": 0.0}
        self._t_us: int | None = None

    def update(self, t_us: int, gyro, accel, flying: bool) -> None:
        """One IMU sample (``gyro`` rad/s, ``accel`` m/s², B frame) at ``t_us``; ``flying``: the
        stuck test runs. A sample no newer than the last one seen (the same frame fed again) is
        ignored: a stuck sensor repeats its value with fresh time stamps."""
        if self._t_us is not None and t_us <= self._t_us:
            return
        self._t_us = int(t_us)
        for part, v in (("gyro", gyro), ("accel", accel)):
            if part in self.failed:
                continue
            x, y, z = float(v[0]), float(v[1]), float(v[2])
            if not math.isfinite(x + y + z):      # a lost sample (a gone part: the estimator's starvation)
                self._last[part] = None
                self._same[part] = 0
                if flying:
                    self._lost[part] += 1.0
                    if self._lost[part] >= self.n_lost:
                        self.failed[part] = ("slow", int(t_us))
                continue
            if self._lost[part] > 0.0:
                self._lost[part] = max(0.0, self._lost[part] - self.leak_lost)
            last = self._last[part]
            self._last[part] = (x, y, z)
            if last is None:
                continue
            if flying and last == (x, y, z):
                self._same[part] += 1
                if self._same[part] >= self.n_stuck:
                    self.failed[part] = ("stuck", int(t_us))
                    continue
            else:
                self._same[part] = 0
            b = self._jump[part]
            if abs(x - last[0]) > b or abs(y - last[1]) > b or abs(z - last[2]) > b:
                self._jumps[part] += 1.0
                if self._jumps[part] >= self.n_jump:
                    self.failed[part] = ("garbage", int(t_us))
            elif self._jumps[part] > 0.0:
                self._jumps[part] = max(0.0, self._jumps[part] - self.leak)
