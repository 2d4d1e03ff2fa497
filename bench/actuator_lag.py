"""Actuator lag and the INDI actuator feedback: the done-when rows of design.md §4.2 (seeds 1-3).

Flies the paper path in-process (EKF feedback, paper wind; the all-at-once row Dryden 5 m/s)
with the *plant's* airframe perturbed and the autopilot's model left nominal
(``fly_in_process(plant=..., sim_overrides=...)``, design.md §3.7), for each actuator feedback
(NI_ACT_FB 0 = modelled, the paper's form; 1 = measured), and writes
``bench/results/actuator_lag.json``: per row and seed the outcome, RMSE and max |error| of
x, y, z [m], θ, ψ [rad], the row's mean RMSE, its ratio to the nominal mean (seeds 1-3
unperturbed) and whether every axis is within 2x.

    PYTHONPATH=$PWD python bench/actuator_lag.py [--seeds 1,2,3] [--rows nominal,motor3_measured]
        [--duration 150] [--set NAME=VALUE] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from autopilot.model.sim_config import load_sim_config
from gcs_scripts.flight import inprocess

AXES = ("x", "y", "z", "theta", "psi")
OUT = Path(__file__).resolve().parent / "results" / "actuator_lag.json"

#: The all-at-once perturbation of the done-when: airframe changes and sensor-noise factors.
ALL_AT_ONCE = ["C_T=x0.9", "mass=x1.2", "inertia=x1.5", "motor_tau=x2", "servo_tau=x2"]
_NOISE_X3 = {"gyro_noise": 3.0, "accel_noise": 3.0, "fix_noise": 3.0}

#: name -> (plant changes, sensor-noise factors, wind, sim overrides, parameter overrides)
ROWS = {
    "nominal": ([], {}, "paper", [], {}),
    "nominal_measured": ([], {}, "paper", [], {"NI_ACT_FB": 1}),
    "motor3_modelled_paper": (["motor_tau=x3"], {}, "paper", [], {"NI_ACT_ID": 0}),
    "motor3_modelled": (["motor_tau=x3"], {}, "paper", [], {}),
    "motor3_measured": (["motor_tau=x3"], {}, "paper", [], {"NI_ACT_FB": 1}),
    "servo3_modelled": (["servo_tau=x3"], {}, "paper", [], {}),
    "servo3_measured": (["servo_tau=x3"], {}, "paper", [], {"NI_ACT_FB": 1}),
    "all_at_once_modelled": (ALL_AT_ONCE, _NOISE_X3, "dryden", ["wind.dryden_mean=5.0"], {}),
    "all_at_once_measured": (ALL_AT_ONCE, _NOISE_X3, "dryden", ["wind.dryden_mean=5.0"], {"NI_ACT_FB": 1}),
}


def _sim_overrides(noise: dict, extra: list) -> list[str]:
    """``sensors.KEY=VALUE`` for the noise factors (of params/sim.yaml's values), then ``extra``."""
    sensors = load_sim_config()["sensors"]
    return [f"sensors.{k}={sensors[k] * f!r}" for k, f in noise.items()] + list(extra)


def fly(row: str, seed: int, duration_s: float | None, extra: dict | None = None) -> dict:
    """One flight of ``row`` (``extra``: parameters set on top of the row's): outcome, RMSE and
    max |error| per axis (over the samples flown; a diverged flight ends early)."""
    changes, noise, wind, sim_extra, params = ROWS[row]
    params = {**params, **(extra or {})}
    t0 = time.perf_counter()
    r = inprocess.fly_in_process("paper", wind=wind, seed=seed, param_overrides=params, duration_s=duration_s,
                                 plant=changes, sim_overrides=_sim_overrides(noise, sim_extra))
    e = np.column_stack([r.pos - r.pos_d, r.euler[:, 1] - r.euler_d[:, 1],
                         (r.euler[:, 2] - r.euler_d[:, 2] + np.pi) % (2 * np.pi) - np.pi])
    ok = r.outcome == "ok" and bool(np.all(np.isfinite(e)) and np.max(np.abs(e[:, :3])) < 5.0)
    e = np.nan_to_num(e, nan=1e9)
    return {"seed": seed, "outcome": r.outcome if r.outcome != "ok" or ok else "diverged",
            "t_end_s": float(r.t[-1]) if len(r.t) else 0.0,
            "rmse": dict(zip(AXES, map(float, np.sqrt(np.mean(e ** 2, axis=0))))),
            "max_abs_error": dict(zip(AXES, map(float, np.max(np.abs(e), axis=0)))),
            "max_abs_phi_rad": float(np.max(np.abs(r.euler[:, 0]))),
            "wall_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--rows", default=",".join(ROWS))
    ap.add_argument("--duration", type=float, default=None, help="path time [s] (default: the whole path)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a parameter for every flight (repeatable)")
    a = ap.parse_args(argv)
    extra = {}
    for item in a.set:
        name, _, value = item.partition("=")
        extra[name] = float(value)
    seeds = [int(s) for s in a.seeds.split(",")]
    rows = ["nominal"] + [r for r in a.rows.split(",") if r != "nominal"]
    out = {"seeds": seeds, "case": "paper", "feedback": "ekf", "duration_s": a.duration, "params": extra,
           "rows": {}}
    for row in rows:
        flights = [fly(row, s, a.duration, extra) for s in seeds]
        good = [f for f in flights if f["outcome"] == "ok"]
        mean = None
        if len(good) == len(flights):
            mean = {k: float(np.mean([f["rmse"][k] for f in good])) for k in AXES}
        changes, noise, wind, sim_extra, params = ROWS[row]
        out["rows"][row] = {"plant": changes, "sim": _sim_overrides(noise, sim_extra), "wind": wind,
                            "params": params, "flights": flights, "mean_rmse": mean}
        print(row, [f["outcome"] for f in flights], mean and {k: round(v, 4) for k, v in mean.items()},
              flush=True)
    nominal = out["rows"]["nominal"]["mean_rmse"]
    out["nominal_mean_rmse"] = nominal
    for rec in out["rows"].values():
        m = rec["mean_rmse"]
        ratio = None if m is None or nominal is None else {k: m[k] / nominal[k] for k in AXES}
        rec["ratio_to_nominal"] = ratio
        rec["within_2x"] = ratio is not None and all(v <= 2.0 for v in ratio.values())
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"{'row':<24}" + "".join(f"{k:>9}" for k in AXES) + "  within 2x")
    for row, rec in out["rows"].items():
        r = rec["ratio_to_nominal"]
        cells = "".join(f"{r[k]:>9.2f}" for k in AXES) if r else f"{'diverged/failed':>45}"
        print(f"{row:<24}{cells}  {rec['within_2x']}")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
