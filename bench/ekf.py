"""Benchmark of the Navig8 EKF (design.md §5 costs): median µs per call.

    /work/venv/bin/python bench/ekf.py [--out bench/results/ekf.json] [--steps 5000] [--seed 1]

Measures, on a seeded noisy sensor stream of a slow circle at the default rates (IMU and mag
every 100 Hz step, fix and baro every 2nd step):

* ``isolated``: each public call alone -- ``predict``, ``update_position``, ``update_mag``,
  ``update_baro`` (fused, EKF_BARO_MODE = 2), ``nav``, ``flags``, ``health`` -- with fusion at arrival
  (``delayed_fusion=False``) so each call does exactly its own work;
* ``step``: one whole 100 Hz step with the default fusion horizon (predict + the step's
  updates, wherever the horizon makes them run), median and mean, and with ``nav()``;
* the same for the filterpy reference backend;
* with ``--closed-loop``: the EKF's consistency on the real plant, in the loop (the in-process
  flight of ``navig8 fly paper --in-process``: sitl plant and sensors, paper wind, FlightCore with
  EKF feedback): average NEES against the plant truth (biases from the sensor suite), position and
  attitude RMS error, NIS per sensor.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from autopilot.estimation.ekf import EkfConfig, Navig8EKF
from autopilot.model.datatypes import BaroSample, ImuSample, MagSample, PositionFix
from autopilot.model.frames import R_from_euler, quat_from_euler, w_from_ned

G = 9.81
MAG_W = w_from_ned([0.21, 0.0, 0.43])
DT_US = 10_000


def stream(n: int, seed: int):
    """Sensor samples of a 2 m circle at 0.2 rad/s, yawing with it (truth exact, noise of §3.6)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT_US * 1e-6
    w = 0.2
    p = np.stack([2 * np.cos(w * t), 2 * np.sin(w * t), np.full(n, 2.0)], -1)
    v = np.stack([-2 * w * np.sin(w * t), 2 * w * np.cos(w * t), np.zeros(n)], -1)
    a = np.stack([-2 * w * w * np.cos(w * t), -2 * w * w * np.sin(w * t), np.zeros(n)], -1)
    imu, mag, fix, baro = [], [], [], []
    for k in range(n):
        R = R_from_euler(0.0, 0.0, w * t[k])
        tu = k * DT_US
        imu.append(ImuSample(tu, np.array([0.0, 0.0, w]) + rng.normal(0, 0.003, 3),
                             R.T @ (a[k] + [0.0, 0.0, G]) + rng.normal(0, 0.03, 3)))
        mag.append(MagSample(tu, R.T @ MAG_W + rng.normal(0, 0.003, 3)))
        fix.append(PositionFix(tu, p[k] + rng.normal(0, 0.01, 3), np.full(3, 1e-4)))
        baro.append(BaroSample(tu, float(p[k, 2] + rng.normal(0, 0.1)), 1000.0))
    return p[0], v[0], quat_from_euler(0.0, 0.0, 0.0), imu, mag, fix, baro


def _med(xs) -> float:
    return float(np.median(xs)) * 1e-3


def bench_isolated(cfg: EkfConfig, data, n: int) -> dict:
    p0, v0, q0, imu, mag, fix, baro = data
    ekf = Navig8EKF(cfg.replace(delayed_fusion=False, baro_mode=2))
    ekf.initialise(0, p0, v0, q0)
    tp, tf, tm, tb, tn, th, tg = [], [], [], [], [], [], []
    clk = time.perf_counter_ns
    for k in range(1, n):
        t0 = clk()
        ekf.predict(imu[k])
        t1 = clk()
        ekf.update_mag(mag[k])
        t2 = clk()
        tp.append(t1 - t0)
        tm.append(t2 - t1)
        if k % 2 == 0:
            t0 = clk()
            ekf.update_position(fix[k - 1])
            t1 = clk()
            ekf.update_baro(baro[k])
            t2 = clk()
            tf.append(t1 - t0)
            tb.append(t2 - t1)
        t0 = clk()
        ekf.nav()
        t1 = clk()
        ekf.flags()
        t2 = clk()
        ekf.health()
        t3 = clk()
        tn.append(t1 - t0)
        tg.append(t2 - t1)
        th.append(t3 - t2)
    h = ekf.health()
    assert not h.diverged, h.diverged_reason
    res = {"predict_us": _med(tp), "update_mag_us": _med(tm), "update_position_us": _med(tf),
           "update_baro_us": _med(tb), "nav_us": _med(tn), "flags_us": _med(tg), "health_us": _med(th)}
    res["sum_per_step_us"] = (res["predict_us"] + res["update_mag_us"]
                              + 0.5 * (res["update_position_us"] + res["update_baro_us"]))
    return res


def bench_step(cfg: EkfConfig, data, n: int) -> dict:
    p0, v0, q0, imu, mag, fix, baro = data
    ekf = Navig8EKF(cfg)
    ekf.initialise(0, p0, v0, q0)
    ts, tsn = [], []
    clk = time.perf_counter_ns
    for k in range(1, n):
        t0 = clk()
        ekf.predict(imu[k])
        ekf.update_mag(mag[k])
        if k % 2 == 0:
            ekf.update_position(fix[k - 1])         # 10 ms latency
            ekf.update_baro(baro[k])
        t1 = clk()
        ekf.nav()
        t2 = clk()
        ts.append(t1 - t0)
        tsn.append(t2 - t0)
    h = ekf.health()
    assert not h.diverged and h.fix.accepted > 0.45 * n, h
    return {"step_median_us": _med(ts), "step_mean_us": float(np.mean(ts)) * 1e-3,
            "step_with_nav_median_us": _med(tsn)}


class _NoWind:
    """Zero wind for the alignment phase (as gcs_scripts.flight.inprocess does)."""

    def update(self, t_s, pos_W, vel_W, R_WB):
        z = np.zeros(3)
        return z, z


def closed_loop(wind: str, seed: int, duration_s: float) -> dict:
    """EKF consistency in the in-process closed loop on the paper path."""
    from autopilot.core import FlightCore
    from autopilot.model.airframe import DEFAULT_AIRFRAME_PATH, Airframe
    from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config
    from autopilot.navigation.trajectory import make_trajectory
    from autopilot.params.store import DEFAULT_VALUES_PATH, ParamStore
    from gcs_scripts.flight.inprocess import HOVER_HEIGHT_M
    from sitl.plant import Plant

    airframe = Airframe.from_yaml(DEFAULT_AIRFRAME_PATH)
    sim = load_sim_config(DEFAULT_SIM_PATH)
    params = ParamStore.load(values_path=DEFAULT_VALUES_PATH, persist=False)
    traj = make_trajectory("paper", np.array([0.0, 0.0, HOVER_HEIGHT_M]), tilt_max_rad=airframe.tilt_max)
    plant = Plant.from_sim(airframe, sim, wind, seed)
    ref0 = traj.reference(0.0)
    trim = plant.hover_trim(ref0.theta, ref0.psi)
    plant.reset(plant.hover_trim_state(ref0.pos_W, ref0.theta, ref0.psi))
    dt = 1.0 / float(sim["link"]["imu_rate_hz"])
    core = FlightCore(airframe, params, w_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float)),
                      dt, feedback="ekf")
    core.reset(trim.command, trim.actuators)
    real_wind, plant.wind = plant.wind, _NoWind()
    frame = plant.frame()
    while not core.aligned:
        frame = plant.step(core.step(frame, None, armed=True).cmd)
    plant.wind = real_wind
    t0 = plant.time_us
    nees, ep, ea = [], [], []
    for _ in range(int(round(duration_s / dt)) + 1):
        out = core.step(frame, traj.reference((frame.time_us - t0) * 1e-6), armed=True)
        tr = frame.truth
        truth = (tr.pos_W, tr.vel_W, tr.q_WB, plant.sensors.gyro_bias, plant.sensors.accel_bias)
        dx = core.ekf.error_state(*truth)
        nees.append(core.ekf.nees(*truth))
        ep.append(dx[0:3])
        ea.append(dx[6:9])
        frame = plant.step(out.cmd)
    ep, ea = np.array(ep), np.array(ea)
    h = core.ekf.health()
    return {"wind": wind, "seed": seed, "duration_s": duration_s, "nees_avg": float(np.mean(nees)),
            "pos_rms_m": float(np.sqrt(np.mean(np.sum(ep ** 2, 1)))),
            "att_rms_deg": float(np.degrees(np.sqrt(np.mean(np.sum(ea ** 2, 1))))),
            "nis_fix": h.fix.nis_mean, "nis_mag": h.mag.nis_mean, "nis_baro": h.baro.nis_mean,
            "rejected": {"fix": h.fix.rejected, "mag": h.mag.rejected, "baro": h.baro.rejected},
            "diverged": h.diverged, "starved": h.starved}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "ekf.json"))
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--closed-loop", action="store_true", help="also the closed-loop consistency run")
    ap.add_argument("--wind", default="paper", help="wind of the closed-loop run (default paper)")
    args = ap.parse_args(argv)
    data = stream(args.steps, args.seed)
    cfg = EkfConfig.defaults(MAG_W, G)
    bench_isolated(cfg, data, 200)                 # JIT / cache warm-up
    bench_step(cfg, data, 200)
    out = {
        "steps": args.steps,
        "rates": {"imu_hz": 100, "mag_hz": 100, "fix_hz": 50, "baro_hz": 50},
        "numba": {"isolated": bench_isolated(cfg, data, args.steps),
                  "step": bench_step(cfg, data, args.steps)},
    }
    fp = cfg.replace(backend="filterpy")
    nf = min(args.steps, 2000)
    out["filterpy"] = {"isolated": bench_isolated(fp, data, nf), "step": bench_step(fp, data, nf)}
    if args.closed_loop:
        out["closed_loop"] = closed_loop(args.wind, args.seed, 150.0)
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
