"""Sensor frames for the codec and link tests: one fixed frame, and seeded random ones."""

from __future__ import annotations

import numpy as np

from autopilot.model import frames
from autopilot.model.datatypes import (
    BaroSample,
    GpsFix,
    ImuSample,
    MagSample,
    PositionFix,
    SensorFrame,
    TruthState,
)

G = 9.81


def make_frame(t=1_230_000, with_mag=True, with_baro=True, with_fix=True, with_gps=True):
    rng = np.random.default_rng(3)
    truth = TruthState(t, np.array([3.2, -1.7, 2.4]), np.array([0.5, -0.25, 0.1]),
                       frames.quat_from_euler(0.1, -0.2, 0.7), np.array([0.01, -0.3, 0.2]),
                       np.array([0.2, 0.1, -0.4]))
    return SensorFrame(
        time_us=t,
        imu=ImuSample(t, rng.normal(size=3) * 0.1, np.array([0.3, -0.2, G])),
        mag=MagSample(t, np.array([0.21, 0.02, -0.43])) if with_mag else None,
        baro=BaroSample(t, 2.4, 1000.1) if with_baro else None,
        fix=PositionFix(t - 10_000, np.array([3.19, -1.69, 2.41]), np.full(3, 1e-4)) if with_fix else None,
        gps=GpsFix(t - 5_000, 51.07841, -114.13402, 1113.4, np.array([0.5, -0.25, 0.1]), 0.8, 1.2)
        if with_gps else None,
        truth=truth,
    )


def random_frames(n=200, seed=5):
    """``n`` seeded random frames: every optional sample present or not, NaN and zero vectors."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t = 1_000_000 + 10_000 * k
        v3 = lambda s=1.0: rng.normal(scale=s, size=3)  # noqa: E731
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        gyro, acc = v3(), v3(5.0)
        if k % 17 == 3:
            gyro[1] = np.nan
        if k % 23 == 5:
            acc[:] = 0.0
        out.append(SensorFrame(
            time_us=t, imu=ImuSample(t, gyro, acc),
            mag=MagSample(t, v3(0.3)) if k % 2 else None,
            baro=BaroSample(t, float(rng.normal(5.0)), float(rng.normal(1000.0))) if k % 3 else None,
            fix=PositionFix(t - 10_000, v3(10.0), np.full(3, 1e-4)) if k % 2 == 0 else None,
            gps=GpsFix(t, 47.4 + 1e-5 * k, 8.5, 500.0, v3(), 0.3, 0.5) if k % 5 == 0 else None,
            truth=TruthState(t, v3(10.0), v3(3.0), q, v3(), v3(2.0))))
    return out
