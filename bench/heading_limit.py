"""How well the heading can be known without a good magnetometer: the EKF's σ against its error, over seeds.

    python bench/heading_limit.py [--seeds 1 2 3 4 5 6 7 8] [--workers 2 | --dask ADDRESS|local]
                                  [--out bench/results/heading_limit.json]

Each seed flies, in process (150 s paper path, paper wind, EKF), four flights: the nominal, the
magnetometer lost at 60 s (``mag=off@60``), its noise ten times the model (``--sim
sensors.mag_noise=0.03``, the EKF adapting its weight as in flight), and the same noise with the
EKF told it from the start (``--set EKF_MAG_NOISE=0.03``: the filter's model is the plant's).
Per flight: the ψ tracking RMSE and its ratio to the seed's nominal (what docs/faults.md
reports), the RMS of the EKF's heading error (truth minus estimate, world z) and the RMS of its
heading σ (:meth:`Navig8EKF.heading_sd`) over the same samples, their ratio (1 is a consistent
filter), and the ratio the σ predicts: ``sqrt(ψ_nom² − e_nom² + σ²) / ψ_nom`` (the nominal's
tracking error beside the estimate, plus an estimate error at its σ).

The EKF's model is the plant's (params/schema/estimator.yaml matches params/sim.yaml) and the
errors are a few hundredths of a radian, so the linearisation is exact to first order: a filter
whose error matches its σ (consistency ≈ 1 over the seeds) is at the information limit of these
sensors, and the predicted ratio is the expected ψ ratio any estimator on them reaches
(design.md §5.3). The flights run through the batch layer (gcs_scripts.batch), pool or Dask, in
job order: the JSON is the same whatever the backend.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gcs_scripts.batch.executor import make_backend  # noqa: E402

#: the flights of each seed: (label, faults, sim overrides, parameter overrides)
FLIGHTS = (("nominal", (), (), {}),
           ("mag=off@60", ("mag=off@60",), (), {}),
           ("mag_noise x10", (), ("sensors.mag_noise=0.03",), {}),
           ("mag_noise x10, EKF_MAG_NOISE=0.03", (), ("sensors.mag_noise=0.03",), {"EKF_MAG_NOISE": 0.03}))
NEES_EVERY = 10


def fly(job: tuple) -> dict:
    """One flight of ``job`` = (seed, label): the heading figures of the module docstring."""
    from gcs_scripts.flight.inprocess import fly_in_process

    seed, label = job
    _, faults, sim, params = next(f for f in FLIGHTS if f[0] == label)
    r = fly_in_process("paper", wind="paper", feedback="ekf", seed=seed, faults=faults, sim_overrides=sim,
                       param_overrides=params, nees_every=NEES_EVERY)
    d = np.unwrap(r.euler[:, 2]) - np.unwrap(r.euler_d[:, 2])
    e = heading_error(r.est_err[:, 6:9], r.euler[::NEES_EVERY][:len(r.est_err)])
    return {"seed": seed, "label": label, "outcome": r.outcome, "psi_rmse": float(np.sqrt(np.mean(d ** 2))),
            "est_rms": float(np.sqrt(np.mean(e ** 2))), "sd_rms": float(np.sqrt(np.mean(r.est_psi_sd ** 2)))}


def heading_error(dtheta_B: np.ndarray, euler: np.ndarray) -> np.ndarray:
    """World-z component of the body-side attitude errors ``dtheta_B`` (N, 3) at the true ZYX
    Euler angles ``euler`` (N, 3): ``e_zᵀ R δθ`` (the heading_sd's direction)."""
    from autopilot.model.frames import R_from_euler

    u = np.array([R_from_euler(*e)[2, :] for e in euler])       # Rᵀ e_z at each sample
    return np.sum(u * dtheta_B, axis=1)


def summarise(rows: list[dict]) -> dict:
    """Per seed the ratios to its nominal; over the seeds the mean and the worst."""
    nominal = {r["seed"]: r for r in rows if r["label"] == "nominal"}
    out: dict = {"flights": [], "summary": {}}
    for r in rows:
        n = nominal[r["seed"]]
        pred = np.sqrt(max(n["psi_rmse"] ** 2 - n["est_rms"] ** 2, 0.0) + r["sd_rms"] ** 2) / n["psi_rmse"]
        out["flights"].append({**r, "psi_ratio": r["psi_rmse"] / n["psi_rmse"],
                               "consistency": r["est_rms"] / r["sd_rms"], "predicted_ratio": float(pred)})
    for label, *_ in FLIGHTS:
        fl = [f for f in out["flights"] if f["label"] == label]
        ratios = [f["psi_ratio"] for f in fl]
        out["summary"][label] = {
            "psi_ratio_mean": float(np.mean(ratios)), "psi_ratio_max": float(np.max(ratios)),
            "psi_ratio_min": float(np.min(ratios)),
            "predicted_ratio_mean": float(np.mean([f["predicted_ratio"] for f in fl])),
            # consistency over the seeds: RMS error over RMS σ, pooled
            "consistency": float(np.sqrt(np.mean([f["est_rms"] ** 2 for f in fl])
                                         / np.mean([f["sd_rms"] ** 2 for f in fl])))}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6, 7, 8])
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--dask", default=None)
    ap.add_argument("--out", type=Path, default=Path("bench/results/heading_limit.json"))
    a = ap.parse_args(argv)
    jobs = [(s, label) for s in a.seeds for label, *_ in FLIGHTS]
    with make_backend(a.workers, a.dask) as backend:
        results = backend.run(fly, jobs)
    failed = [j for j, r in zip(jobs, results) if not r.ok]
    if failed:
        print(f"heading_limit: flights failed: {failed}", file=sys.stderr)
        return 1
    out = summarise([r.value for r in results])
    out["seeds"] = a.seeds
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=1) + "\n")
    print("| flight | ψ ratio, seeds: mean (min-max) | predicted by the EKF's σ: mean | error/σ |")
    print("|---|---|---|---|")
    for label, s in out["summary"].items():
        print(f"| {label} | {s['psi_ratio_mean']:.2f} ({s['psi_ratio_min']:.2f}-{s['psi_ratio_max']:.2f}) "
              f"| {s['predicted_ratio_mean']:.2f} | {s['consistency']:.2f} |")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
