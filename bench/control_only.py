"""Benchmark: one CascadeController step (controller + allocation), median µs, as JSON.

The inputs are recorded from a truth-feedback flight of the paper path on the sitl plant
(so the network learns, the filters move, and the allocation runs its real path); the same
inputs are then replayed into a fresh controller and each ``update`` call is timed with
``time.perf_counter``. Several repeats are taken and both the median of all samples and the
smallest per-repeat median are reported (the machine is shared: the minimum is the
least-disturbed figure). The saturated-allocation path (bounded WLS) is timed separately.

    /work/venv/bin/python bench/control_only.py [--steps N] [--repeats R] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

import numpy as np

from autopilot.control.controller import CascadeController, ControlGains
from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ImuSample, NavState
from autopilot.model.frames import euler_from_quat
from autopilot.navigation.trajectory import make_trajectory


class _TruthImu:
    def measure(self, time_us, truth, specific_force_B):
        return ImuSample(time_us, truth.omega_B.copy(), specific_force_B.copy()), None, None, None, None


def _nav(tr) -> NavState:
    z3 = np.zeros(3)
    return NavState(tr.time_us, tr.pos_W, tr.vel_W, tr.q_WB, euler_from_quat(tr.q_WB), tr.omega_B, tr.accel_W,
                    z3, z3)


def record(af: Airframe, gains: ControlGains, steps: int):
    """Fly the paper path with paper wind (truth feedback); return the inputs and the start."""
    from autopilot.model.sim_config import load_sim_config
    from sitl.plant import Plant
    from sitl.wind import make_wind

    cfg = load_sim_config()
    plant = Plant(af, cfg, make_wind("paper", cfg["wind"], np.random.SeedSequence(1)), _TruthImu())
    traj = make_trajectory("paper", np.array([0.0, 0.0, 5.0]), tilt_max_rad=af.tilt_max)
    r0 = traj.reference(0.0)
    start = plant.hover_trim_state(r0.pos_W, r0.theta, r0.psi)
    plant.reset(start)
    c = CascadeController(af, gains, plant.dt_s)
    fr = plant.frame()
    c.reset(_nav(fr.truth), start.actuators)
    inputs = []
    for k in range(steps):
        ref = traj.reference(k * plant.dt_s)
        args = (_nav(fr.truth), fr.imu.gyro_B, fr.imu.accel_B, ref)
        inputs.append(args)
        out = c.update(*args)
        fr = plant.step(out.actuator_command(fr.time_us, True))
    return inputs, start.actuators, plant.dt_s


def time_replay(af, gains, inputs, act0, dt_s, repeats: int) -> tuple[list[float], list[float]]:
    all_us, medians = [], []
    for _ in range(repeats):
        c = CascadeController(af, gains, dt_s)
        c.reset(inputs[0][0], act0)
        ts = []
        for args in inputs:
            t0 = time.perf_counter()
            c.update(*args)
            ts.append(time.perf_counter() - t0)
        us = [t * 1e6 for t in ts]
        all_us += us
        medians.append(float(np.median(us)))
    return all_us, medians


def time_wls(af, gains, n: int) -> float:
    from autopilot.control.allocation import Allocator

    alloc = Allocator(af, gains.allocation)
    v = np.array([0.4, -0.3, 0.2, 0.0, 200.0])
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        alloc.allocate(v)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts) * 1e6)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="recorded steps (10 ms each)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None, help="write the result here (default: stdout only)")
    a = ap.parse_args(argv)
    af = Airframe.from_yaml()
    gains = ControlGains.defaults()
    inputs, act0, dt_s = record(af, gains, a.steps)
    all_us, medians = time_replay(af, gains, inputs, act0, dt_s, a.repeats)
    res = {
        "benchmark": "controller+allocation step (CascadeController.update)",
        "steps": a.steps,
        "repeats": a.repeats,
        "median_us": float(np.median(all_us)),
        "min_of_medians_us": min(medians),
        "p90_us": float(np.percentile(all_us, 90)),
        "wls_allocation_median_us": time_wls(af, gains, 500),
        "target_us": 60.0,
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "load_avg_1min": _loadavg(),
    }
    text = json.dumps(res, indent=2)
    print(text)
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


def _loadavg() -> float:
    try:
        import os

        return float(os.getloadavg()[0])
    except (OSError, AttributeError):
        return math.nan


if __name__ == "__main__":
    raise SystemExit(main())
