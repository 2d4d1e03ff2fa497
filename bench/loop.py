"""Two-process loop benchmark (design.md §6.1-§6.2, §7).

Starts ``python -m autopilot`` and ``python -m sitl`` as a :class:`gcs_scripts.flight.launch.SitlPair`
(free ports, lockstep, ``--speed max``, EKF in the loop, default telemetry), connects as a
ground station, and measures:

1. the time to download all parameters: PARAM_REQUEST_LIST until every one of the N
   PARAM_VALUEs has arrived (:meth:`gcs_scripts.client.vehicle.Vehicle.fetch_all_params`), repeated,
   on the ground while the pair steps at full speed (target < 0.3 s);
2. the real-time factor of the paper path (design.md §7, 150 s) flown by the ground-station
   flight card (:func:`gcs_scripts.flight.plan.fly_case`: arm, take off, move to the start,
   time-tagged offboard setpoints ahead of the vehicle clock, land): simulated seconds over
   wall seconds **of the path phase** (target ≥ 20×; ArduPilot's autotest runs its C++ SITL
   at 8× by default);
3. the µs spent per step on each side over the path phase: CPU time (utime + stime from
   /proc/PID/stat) of the autopilot process, of the plant process and of this ground-station
   process, divided by the steps simulated; plus the wall time per step and the autopilot's
   own figure (its exit line: wall time inside its step, sockets excluded). Lockstep is
   serial, so 10 ms / (plant + autopilot CPU per step) estimates the factor an idle machine
   reaches, whatever the load during the measurement.

The path clock is read from the vehicle's ``time_boot_ms`` (the plant's simulation time): a
listener samples (vehicle time, wall time, the three CPU times) every ``SAMPLE_EVERY_MS``
of vehicle time and the path window is cut from the samples nearest its ends.

Usage::

    python bench/loop.py [--out bench/results/loop.json] [--duration S] [--wind none|paper]
                         [--param-repeats N] [--truth-log] [--repeats N]

``--truth-log`` also has the plant write its ground-truth CSV and the script ask for the
forwarded truth (SR_TRUTH) at 100 Hz, as a scoring script without a truth CSV does (not
"default telemetry": off by default).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot.navigation.trajectory import make_trajectory
from gcs_scripts.client import vehicle as client
from gcs_scripts.client.streams import TRUTH_STREAM_HZ
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.plan import FlightPlan, fly_case

ROOT = Path(__file__).resolve().parent.parent
#: The loop's speed targets (real-time factor of the two-process flight, the speed table of docs/results.md).
TARGET_REALTIME_FACTOR = 20.0
TARGET_PARAM_DOWNLOAD_S = 0.3
#: Vehicle-time spacing of the listener's samples [ms].
SAMPLE_EVERY_MS = 500
CONNECT_TIMEOUT_S = 30.0
WAIT_TIMEOUT_S = 120.0


def cpu_s(pid: int) -> float:
    """CPU time (user + system) of process ``pid`` so far [s] (/proc/PID/stat fields 14, 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class Sample:
    """One reading: vehicle time [ms], wall [s], CPU of autopilot, plant, this process [s]."""

    vehicle_ms: int
    wall_s: float
    autopilot_cpu_s: float
    plant_cpu_s: float
    gcs_cpu_s: float


class Sampler:
    """A Vehicle listener taking a :class:`Sample` every ``SAMPLE_EVERY_MS`` of vehicle time."""

    def __init__(self, autopilot_pid: int, plant_pid: int):
        self.pids = (autopilot_pid, plant_pid)
        self.samples: list[Sample] = []
        self._next_ms = 0

    def __call__(self, msg) -> None:
        t_ms = getattr(msg, "time_boot_ms", None)
        if t_ms is None or t_ms < self._next_ms:
            return
        self._next_ms = t_ms + SAMPLE_EVERY_MS
        self.samples.append(Sample(int(t_ms), time.perf_counter(), cpu_s(self.pids[0]), cpu_s(self.pids[1]),
                                   time.process_time()))

    def nearest(self, vehicle_ms: int) -> Sample:
        """The sample closest to ``vehicle_ms``."""
        return min(self.samples, key=lambda s: abs(s.vehicle_ms - vehicle_ms))


def param_download(v: client.Vehicle, repeats: int) -> dict:
    """Time ``repeats`` full downloads (PARAM_REQUEST_LIST until all N arrived) [s]."""
    times, count = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        values = v.fetch_all_params(timeout_s=WAIT_TIMEOUT_S)
        times.append(time.perf_counter() - t0)
        count = len(values)
    return {"count": count, "times_s": times, "median_s": statistics.median(times), "max_s": max(times),
            "target_s": TARGET_PARAM_DOWNLOAD_S,
            "meets_target": statistics.median(times) < TARGET_PARAM_DOWNLOAD_S}


def _step_ms(pair: SitlPair) -> float:
    for line in pair.procs[1].lines:
        m = re.search(r"step (\d+) us\)", line)
        if m:
            return int(m.group(1)) / 1000.0
    raise RuntimeError("the plant did not report its step")


def _autopilot_wall_us(lines: list[str]) -> float | None:
    for line in reversed(lines):
        m = re.search(r"(\d+) steps, (\d+) µs per step", line)
        if m:
            return float(m.group(2))
    return None


def run(*, duration_s: float, wind: str, seed: int, param_repeats: int, truth_log: bool) -> dict:
    """Start the pair, measure (module docstring), stop it; the result as a dict."""
    tmp = Path(tempfile.mkdtemp(prefix="navig8-bench-"))
    pair = SitlPair(wind=wind, seed=seed, speed="max", feedback="ekf", params_values={},
                    truth_log=tmp / "truth.csv" if truth_log else None)
    plan = FlightPlan()
    trajectory = make_trajectory("paper", (0.0, 0.0, plan.hover_height_m), duration_s=duration_s)
    try:
        with pair:
            step_ms = _step_ms(pair)
            v = client.connect(pair.api_connect, timeout_s=CONNECT_TIMEOUT_S, progress=None)
            try:
                params = param_download(v, param_repeats)
                if truth_log:
                    v.set_message_interval(client.mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
                                           TRUTH_STREAM_HZ)
                sampler = Sampler(pair.procs[0].popen.pid, pair.procs[1].popen.pid)
                v.listeners.append(sampler)
                times = fly_case(v, trajectory, plan, timeout_s=WAIT_TIMEOUT_S)
            finally:
                v.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    ap_wall_us = _autopilot_wall_us(pair.procs[0].lines)
    a, b = sampler.nearest(times.path_start_ms), sampler.nearest(times.path_end_ms)
    sim_s = (b.vehicle_ms - a.vehicle_ms) / 1000.0
    wall_s = b.wall_s - a.wall_s
    steps = (b.vehicle_ms - a.vehicle_ms) / step_ms
    rtf = sim_s / wall_s
    per_step = {
        "autopilot_cpu_us": 1e6 * (b.autopilot_cpu_s - a.autopilot_cpu_s) / steps,
        "plant_cpu_us": 1e6 * (b.plant_cpu_s - a.plant_cpu_s) / steps,
        "ground_station_cpu_us": 1e6 * (b.gcs_cpu_s - a.gcs_cpu_s) / steps,
        "wall_us": 1e6 * wall_s / steps,
        "autopilot_reported_step_wall_us": ap_wall_us,
    }
    # lockstep is serial: the plant waits for the answer, the autopilot for the next sample, so
    # on an idle machine a step costs at least both sides' CPU (the autopilot's telemetry, sent
    # after its answer, overlaps the plant): a load-independent estimate of the attainable factor
    serial_us = per_step["autopilot_cpu_us"] + per_step["plant_cpu_us"]
    telemetry = "default" + (" + HIL_STATE_QUATERNION 100 Hz" if truth_log else "")
    return {
        "config": {"case": "paper", "path_s": duration_s, "wind": wind, "seed": seed, "feedback": "ekf",
                   "speed": "max", "telemetry": telemetry,
                   "truth_log": truth_log, "step_ms": step_ms},
        "realtime_factor": rtf,
        "target_realtime_factor": TARGET_REALTIME_FACTOR,
        "meets_realtime_target": rtf >= TARGET_REALTIME_FACTOR,
        "cpu_bound_realtime_factor": 1000.0 * step_ms / serial_us,
        "path_phase": {"sim_s": sim_s, "wall_s": wall_s, "steps": steps,
                       "vehicle_ms": [a.vehicle_ms, b.vehicle_ms]},
        "param_download": params,
        "per_step": per_step,
        "load_average_at_end": list(os.getloadavg()),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
    }


def _report(res: dict) -> str:
    p, s = res["param_download"], res["per_step"]
    ok = {True: "meets", False: "MISSES"}
    return "\n".join([
        f"two-process loop, paper path {res['config']['path_s']:g} s, wind {res['config']['wind']}, EKF, "
        f"{res['config']['telemetry']} telemetry, --speed max",
        f"  real-time factor (path phase): {res['realtime_factor']:.2f}x   target >= "
        f"{TARGET_REALTIME_FACTOR:g}x: {ok[res['meets_realtime_target']]}; CPU-bound on an idle machine "
        f"(plant + autopilot CPU per step in series): {res['cpu_bound_realtime_factor']:.1f}x",
        f"  parameter download ({p['count']} params, {len(p['times_s'])} runs): median "
        f"{p['median_s']:.3f} s, max {p['max_s']:.3f} s   target < {TARGET_PARAM_DOWNLOAD_S:g} s: "
        f"{ok[p['meets_target']]}",
        f"  per step: autopilot {s['autopilot_cpu_us']:.0f} us CPU, plant {s['plant_cpu_us']:.0f} us CPU, "
        f"ground station {s['ground_station_cpu_us']:.0f} us CPU, wall {s['wall_us']:.0f} us "
        f"(autopilot's own step, wall: {s['autopilot_reported_step_wall_us']} us)",
        f"  load average at the end {np.round(res['load_average_at_end'], 2).tolist()} on {res['cpus']} CPUs",
    ])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "loop.json", metavar="PATH")
    ap.add_argument("--duration", type=float, default=150.0, metavar="S", help="path time (default 150 s)")
    ap.add_argument("--wind", default="none", help="plant wind model (default none, paper Test 1)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--param-repeats", type=int, default=5, metavar="N")
    ap.add_argument("--truth-log", action="store_true",
                    help="truth CSV and forwarded truth at 100 Hz (default off)")
    ap.add_argument("--repeats", type=int, default=1, metavar="N",
                    help="fly N times (a fresh pair each) and report the run of median real-time factor, "
                         "with every run's factor (the machine drifts by +-25 %% within minutes)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    runs = []
    for _ in range(args.repeats):
        runs.append(run(duration_s=args.duration, wind=args.wind, seed=args.seed,
                        param_repeats=args.param_repeats, truth_log=args.truth_log))
        if args.repeats > 1:
            print(f"  run {len(runs)}: {runs[-1]['realtime_factor']:.2f}x", flush=True)
    factors = [r["realtime_factor"] for r in runs]
    res = dict(sorted(runs, key=lambda r: r["realtime_factor"])[(len(runs) - 1) // 2])  # the median run
    res["realtime_factor_runs"] = factors
    res["realtime_factor_median"] = statistics.median(factors)
    res["realtime_factor_max"] = max(factors)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2) + "\n")
    print(_report(res))
    if len(runs) > 1:
        print(f"  {len(runs)} runs: median {res['realtime_factor_median']:.2f}x, max {max(factors):.2f}x, "
              f"min {min(factors):.2f}x (the lines above are the median run's)")
    print(f"JSON: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
