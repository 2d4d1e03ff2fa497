"""What the allocation over eight signals costs (design.md §4.8): µs per allocation in each
NI_ALLOC_MODE, and the in-process real-time factor of the paper flight in mode 2 against mode 0,
side by side in one run.

1. **Per step**: :meth:`autopilot.control.allocation.Allocator.allocate` on the same demands in
   modes 0, 1 and 2 (unsaturated demands around the hover, and saturated ones beyond the
   limits), with an actuator model off its steady state (modes 1 and 2 read its speeds and
   pitches), in ``--rounds`` rounds with the modes' order rotated; median µs per call.
2. **Flight** (``--flight-s`` > 0): the paper path (paper wind, EKF, seed 1) in process for
   ``--flight-s`` seconds, mode 0 and mode 2 alternately, ``--flights`` times each, the order
   swapped every round; the real-time factor of each and the median of the per-round ratios
   mode 2 / mode 0 (a load change hits both alike). Requirement: at least 0.8. Also the median
   over the steps of each flight's autopilot + plant step time (core_us + plant_us: a median
   filters out the preemptions a loaded machine adds to the wall-clock RTF), and its ratio.

Writes ``bench/results/allocation.json`` (``--out``) with the machine's load average.

Usage::

    python bench/allocation.py [--rounds N] [--flight-s S] [--flights N] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(os.path.dirname(os.path.abspath(__file__))).parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from autopilot.control.actuator_model import ActuatorModel  # noqa: E402
from autopilot.control.allocation import AllocationLimits, Allocator  # noqa: E402
from autopilot.model.airframe import Airframe  # noqa: E402
from autopilot.model.datatypes import ActuatorState  # noqa: E402


def per_call(rounds: int, n: int = 2000) -> dict:
    af = Airframe.from_yaml()
    rng = np.random.default_rng(1)
    easy = [np.array([*rng.normal(0, 0.2, 3), rng.normal(0, 2), rng.uniform(40, 60)]) for _ in range(n)]
    hard = [np.array([*rng.normal(0, 2, 3), rng.normal(0, 40), rng.uniform(120, 160)])
            for _ in range(n // 10)]
    model = ActuatorModel(af, 0.01)
    model.reset(ActuatorState(4700.0, 9000.0, 4900.0, 0.02, -0.03, 0.004, -0.01, 0.002))
    allocs = {m: Allocator(af, AllocationLimits(mode=m)) for m in (0, 1, 2)}
    for a in allocs.values():  # compile and warm
        a.allocate(easy[0], model)
        a.allocate(hard[0], model)
    times = {m: {"unsaturated": [], "saturated": []} for m in allocs}
    order = [0, 1, 2]
    for r in range(rounds):
        for m in order[r % 3:] + order[:r % 3]:
            a = allocs[m]
            for kind, demands in (("unsaturated", easy), ("saturated", hard)):
                t0 = time.perf_counter()
                for v in demands:
                    a.allocate(v, model)
                times[m][kind].append((time.perf_counter() - t0) / len(demands) * 1e6)
    return {f"mode_{m}": {k: statistics.median(v) for k, v in d.items()} for m, d in times.items()}


def flights(seconds: float, count: int) -> dict:
    from gcs_scripts.flight.inprocess import fly_in_process

    rtf = {0: [], 2: []}
    step_us = {0: [], 2: []}
    ratios, step_ratios = [], []
    fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=2.0)  # warm
    for r in range(count):
        here = {}
        for m in ((0, 2) if r % 2 == 0 else (2, 0)):
            res = fly_in_process("paper", wind="paper", feedback="ekf", seed=1, duration_s=seconds,
                                 param_overrides={"NI_ALLOC_MODE": m})
            here[m] = res.real_time_factor
            rtf[m].append(here[m])
            here[("us", m)] = float(np.median(res.core_us + res.plant_us))
            step_us[m].append(here[("us", m)])
        ratios.append(here[2] / here[0])
        step_ratios.append(here[("us", 0)] / here[("us", 2)])
    return {"flight_s": seconds, "rtf_mode_0": rtf[0], "rtf_mode_2": rtf[2],
            "ratio_mode2_over_mode0_median": statistics.median(ratios), "ratios": ratios,
            "step_us_median_mode_0": step_us[0], "step_us_median_mode_2": step_us[2],
            "step_speed_ratio_mode2_over_mode0_median": statistics.median(step_ratios)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--flight-s", type=float, default=60.0)
    ap.add_argument("--flights", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "allocation.json")
    args = ap.parse_args(argv)
    report = {"load_before": os.getloadavg(), "per_call_us": per_call(args.rounds)}
    if args.flight_s > 0:
        report["flight"] = flights(args.flight_s, args.flights)
    report["load_after"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
