"""Plant benchmark: CPU µs per 10 ms of simulated time at the default settings.

Measures, in one run, the same link step (10 RK4 physics substeps at 1 kHz with the
actuator dynamics and the ground contact) through each backend of :mod:`sitl.dynamics`:

* ``numba``      the fused scalar kernel, compiled (``@njit(cache=True, fastmath=False)``);
* ``python``     the same scalar source run by CPython;
* ``reference``  the readable numpy implementation (small-array style, like the prototype);

and the whole :meth:`sitl.plant.Plant.step` (numba kernel + wind + sensors + the frozen
dataclasses) with an ideal sensor stub and with the real ``sitl.sensors`` / ``sitl.wind``.
Two scenarios: hovering at the full-plant trim (no contact) and resting on the ground (all
four feet in contact every stage). The first-call JIT compile time is measured separately, in
a fresh interpreter with an empty numba cache.

Usage::

    python bench/plant.py [--out bench/results/plant.json] [--steps N]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from autopilot.model.airframe import Airframe
from autopilot.model.datatypes import ImuSample
from autopilot.model.sim_config import load_sim_config
from sitl.actuators import command_targets, state_to_array
from sitl.plant import Plant

TARGET_US = 150.0
DEFAULT_OUT = Path(__file__).resolve().parent / "results" / "plant.json"
COMPILE_SNIPPET = """
import time, numpy as np
t0 = time.perf_counter()
from sitl.dynamics import Dynamics, N_STATE
from sitl.ground import GroundParams
from autopilot.model.sim_config import load_sim_config
from autopilot.model.airframe import Airframe
t1 = time.perf_counter()
d = Dynamics(Airframe.from_yaml(), GroundParams.from_section(load_sim_config()["ground"]), 1000.0)
x = np.zeros(N_STATE); x[6] = 1.0; a = np.zeros(5)
t2 = time.perf_counter()
d.advance(x, a, np.zeros(5), np.zeros(3), 10)
t3 = time.perf_counter()
print(t1 - t0, t3 - t2)
"""


class NoWind:
    def update(self, t_s, pos_W, vel_W, R_WB):
        return np.zeros(3), np.zeros(3)


class IdealImu:
    def measure(self, time_us, truth, specific_force_B):
        return ImuSample(time_us, truth.omega_B, specific_force_B), None, None, None, None


def first_call_seconds(cache_dir: str | None) -> dict:
    """Import and first-call time of the kernel in a fresh interpreter."""
    env = dict(os.environ)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", COMPILE_SNIPPET], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    return {"import_s": float(out[0]), "first_call_s": float(out[1])}


def time_steps(step, n: int) -> dict:
    """Median wall time per call and mean CPU time per call [µs]."""
    step()  # warm
    walls = []
    cpu0 = time.process_time()
    for _ in range(n):
        t = time.perf_counter_ns()
        step()
        walls.append(time.perf_counter_ns() - t)
    cpu = (time.process_time() - cpu0) / n * 1e6
    med = statistics.median(walls) / 1e3
    return {"us_per_10ms_median_wall": round(med, 2), "us_per_10ms_cpu_mean": round(cpu, 2),
            "steps_per_s": round(1e6 / med, 1), "real_time_factor": round(1e4 / med, 1), "n_steps": n}


def scenarios(plant: Plant):
    """(name, state, command): hovering at trim, and resting on the ground disarmed."""
    trim = plant.hover_trim()
    return [("hover_at_trim", plant.hover_trim_state([0.0, 0.0, 2.0]), trim.command),
            ("resting_on_ground", plant.resting_state(), replace(trim.command, armed=False))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="JSON output path")
    ap.add_argument("--steps", type=int, default=3000, help="link steps timed for the numba paths")
    args = ap.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        cold = first_call_seconds(tmp)
    first_call_seconds(None)  # populate the default cache (a no-op when it is already there)
    cached = first_call_seconds(None)

    af, cfg = Airframe.from_yaml(), load_sim_config()
    n_steps = {"numba": args.steps, "python": max(20, args.steps // 100),
               "reference": max(10, args.steps // 300)}
    results: dict = {}
    for backend in ("numba", "python", "reference"):
        plant = Plant(af, cfg, NoWind(), IdealImu(), backend=backend)
        dyn = plant.dynamics
        for name, state, cmd in scenarios(plant):
            x = np.concatenate([state.pos_W, state.vel_W, state.q_WB, state.omega_B])
            act = state_to_array(state.actuators)
            target = command_targets(cmd, dyn.actuator_params, act)
            zero = np.zeros(3)
            results[f"kernel_{backend}_{name}"] = time_steps(
                lambda x=x, act=act, target=target, zero=zero, dyn=dyn: dyn.advance(x, act, target, zero, 10),
                n_steps[backend])
    for label, make in (("stub_sensors_no_wind", lambda: Plant(af, cfg, NoWind(), IdealImu())),
                        ("real_sensors_wind_none", lambda: Plant.from_config(wind_name="none", seed=1)),
                        ("real_sensors_wind_dryden", lambda: Plant.from_config(wind_name="dryden", seed=1))):
        plant = make()
        for name, state, cmd in scenarios(plant):
            plant.reset(state)
            results[f"plant_step_{label}_{name}"] = time_steps(lambda p=plant, c=cmd: p.step(c), args.steps)

    headline = results["kernel_numba_hover_at_trim"]["us_per_10ms_median_wall"]
    full_step = results["plant_step_real_sensors_wind_none_hover_at_trim"]["us_per_10ms_median_wall"]
    report = {
        "benchmark": "sitl plant, CPU per 10 ms simulated (1 kHz RK4 x 10 substeps, 100 Hz link)",
        "target_us_per_10ms": TARGET_US,
        "headline_kernel_numba_us_per_10ms": headline,
        "meets_target": headline <= TARGET_US and full_step <= TARGET_US,
        "prototype_numpy_us_per_10ms": 1230.0,
        "jit": {"cold_compile_first_call_s": round(cold["first_call_s"], 3),
                "cached_first_call_s": round(cached["first_call_s"], 4),
                "import_s": round(cached["import_s"], 3)},
        "physics_rate_hz": cfg["physics"]["rate_hz"], "link_rate_hz": cfg["link"]["imu_rate_hz"],
        "machine": {"python": platform.python_version(),
                    "processor": platform.processor() or platform.machine(),
                    "numpy": np.__version__, "numba": __import__("numba").__version__},
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    width = max(len(k) for k in results)
    print(f"{'case':<{width}}  {'µs/10ms (median)':>17}  {'CPU µs (mean)':>13}  {'× real time':>11}")
    for k, r in results.items():
        print(f"{k:<{width}}  {r['us_per_10ms_median_wall']:>17.1f}  {r['us_per_10ms_cpu_mean']:>13.1f}  "
              f"{r['real_time_factor']:>11.1f}")
    print(f"JIT: cold compile + first call {report['jit']['cold_compile_first_call_s']} s, "
          f"cached first call {report['jit']['cached_first_call_s']} s")
    verdict = "met" if report["meets_target"] else "NOT met"
    print(f"target {TARGET_US} µs per 10 ms: {verdict}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
