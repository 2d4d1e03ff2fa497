"""Benchmark of the autopilot step and the in-process loop.

    python bench/control.py [--out bench/results/control.json] [--duration 150]

Flies the paper path in-process (paper wind, EKF in the loop, seed 1) and records, per 100 Hz
step, the wall time of the autopilot step (EKF predict and updates, controller, allocation:
``FlightCore.step``) and of the plant step. Writes the medians and the in-process real-time
factor (plant and autopilot together). Targets: autopilot step <= 150 µs median; in-process
real-time factor >= 30x. A warm-up flight first loads the numba caches.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

import numpy as np

from gcs_scripts.flight.inprocess import fly_in_process


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench/results/control.json"))
    ap.add_argument("--duration", type=float, default=150.0, help="path seconds to fly")
    args = ap.parse_args(argv)
    fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=2.0)  # warm-up (JIT caches)
    r = fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=args.duration)
    res = {
        "benchmark": "control",
        "python": platform.python_version(),
        "machine": platform.machine(),
        "steps": int(r.core_us.size),
        "autopilot_step_us_median": float(np.median(r.core_us)),
        "autopilot_step_us_p90": float(np.percentile(r.core_us, 90)),
        "autopilot_step_target_us": 150.0,
        "plant_step_us_median": float(np.median(r.plant_us)),
        "in_process_real_time_factor": float(r.real_time_factor),
        "in_process_rtf_target": 30.0,
        "sim_time_s": r.sim_time_s,
        "wall_time_s": r.wall_time_s,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2) + "\n")
    for k, v in res.items():
        print(f"{k:32s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
