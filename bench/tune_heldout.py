"""Held-out check of a tuning run: front points that beat Table 2 on the tuning seeds, flown on
seeds they were never tuned on, against Table 2's gains on the same seeds (design.md §7.2).

    python bench/tune_heldout.py out/tune-paper [--seeds 101 102 103 104 105] [--workers 2]
                                 [--out bench/results/tune_heldout.json]

Test 2 (the paper path, paper wind, the run's feedback and parameter file, full duration unless
the run used another): per-axis RMSE, mean over the held-out seeds, for Table 2's gains and for
each candidate (every front point better than Table 2 in both ITAE and ISE; the knee if none
is). ``no_worse_in_any_axis`` says for each candidate whether its mean RMSE is <= Table 2's on
every axis; the per-seed figures and the objectives on the held-out seeds are in the JSON too.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gcs_scripts.analysis.scoring import AXES
from gcs_scripts.batch.executor import make_backend
from gcs_scripts.batch.jobs import FlightJob, run_flight


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103, 104, 105])
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--dask", default=None)
    ap.add_argument("--points", type=int, nargs="+", default=None, metavar="I",
                    help="front indices to fly (default: every point that beats Table 2, else the knee)")
    ap.add_argument("--out", type=Path, default=Path("bench/results/tune_heldout.json"))
    a = ap.parse_args(argv)
    summary = json.loads((a.run_dir / "tune.json").read_text())
    front = json.loads((a.run_dir / "front.json").read_text())
    ev = summary["evaluation"]
    knee = [summary["knee"]] if summary["knee"] is not None else []
    cands = a.points or summary["front_beats_table2"] or knee
    table2 = summary["table2"]["params"]
    sets = [("table2", table2)] + [(f"front[{i}]", front[i]["params"]) for i in cands]

    def jobs(params):
        return [FlightJob(case=ev["case"], wind=ev["wind"], feedback=ev["feedback"], seed=s,
                          duration_s=ev["duration_s"], params_path=ev["params_path"],
                          param_overrides=tuple(params.items())) for s in a.seeds]

    all_jobs = [j for _, p in sets for j in jobs(p)]
    with make_backend(a.workers, a.dask) as backend:
        res = backend.run(run_flight, all_jobs)
    n = len(a.seeds)
    out = {"run_dir": str(a.run_dir), "seeds": a.seeds, "tuning_seeds": ev["seeds"], "sets": {}}
    for k, (name, params) in enumerate(sets):
        rs = res[k * n:(k + 1) * n]
        ok = all(r.ok and r.value["outcome"] == "ok" for r in rs)
        out["sets"][name] = {
            "params": params, "ok": ok,
            "outcomes": [r.value["outcome"] if r.ok else r.error for r in rs],
            "rmse_mean": ({ax: float(np.mean([r.value["rmse"][ax] for r in rs])) for ax in AXES}
                          if ok else None),
            "rmse_per_seed": [r.value["rmse"] if r.ok else None for r in rs],
            "itae_mean": float(np.mean([r.value["itae"] for r in rs])) if ok else None,
            "ise_mean": float(np.mean([r.value["ise"] for r in rs])) if ok else None,
        }
    t2 = out["sets"]["table2"]
    ref = t2["rmse_mean"]
    for name, s in out["sets"].items():
        if name != "table2":
            ok = bool(s["ok"] and t2["ok"])
            s["no_worse_in_any_axis"] = ok and all(s["rmse_mean"][ax] <= ref[ax] for ax in AXES)
            s["beats_table2_objectives_heldout"] = ok and (s["itae_mean"] < t2["itae_mean"]
                                                           and s["ise_mean"] < t2["ise_mean"])
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(out, indent=2) + "\n")
    for name, s in out["sets"].items():
        r = s["rmse_mean"]
        line = " ".join(f"{ax} {r[ax]:.4f}" for ax in AXES) if r else "failed"
        extra = "" if name == "table2" else f"  no worse in any axis: {s['no_worse_in_any_axis']}"
        print(f"{name:>10}: {line}  ITAE {s['itae_mean']} ISE {s['ise_mean']}{extra}")
    print(f"written {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
