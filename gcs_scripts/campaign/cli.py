"""``navig8 campaign CONFIG --runs N --workers W [--dask ...] --out DIR`` (design.md §7.4)."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from autopilot.model.airframe import ConfigError
from gcs_scripts.batch.executor import make_backend
from gcs_scripts.batch.jobs import run_flight
from gcs_scripts.campaign.config import load_campaign, nominal_jobs, sample_run
from gcs_scripts.campaign.report import plot_campaign, summarise

__all__ = ["add_parser", "run", "run_campaign"]


def add_parser(sub, add_backend_args) -> None:
    p = sub.add_parser("campaign", help="Monte Carlo campaign of in-process flights from a YAML config")
    p.add_argument("config", type=Path, help="campaign YAML (e.g. params/campaigns/margins.yaml)")
    p.add_argument("--runs", type=int, required=True, metavar="N")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="override the config's path time per flight [s]")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    add_backend_args(p)


def run_campaign(config: Path, runs: int, backend, duration_s: float | None = None, progress: bool = True):
    """Sample, fly (nominal reference first) and summarise; returns the campaign.json record."""
    c = load_campaign(config)
    if duration_s is not None:
        c = replace(c, duration_s=float(duration_s))
    drawn = [sample_run(c, i) for i in range(runs)]
    jobs = [j for j, _ in drawn]
    nominal = nominal_jobs(c)
    bar = tqdm(total=len(jobs) + len(nominal), desc="campaign", unit="flight", disable=not progress)
    results = backend.run(run_flight, nominal + jobs, on_done=lambda _r: bar.update(1))
    bar.close()
    return summarise(c, jobs, [s for _, s in drawn], results[len(nominal):], results[:len(nominal)])


def run(a) -> int:
    if a.runs < 1:
        print("navig8 campaign: --runs must be >= 1", file=sys.stderr)
        return 2
    try:
        load_campaign(a.config)
    except (ConfigError, OSError) as exc:
        print(f"navig8 campaign: {exc}", file=sys.stderr)
        return 2
    try:
        with make_backend(a.workers, a.dask) as backend:
            rec = run_campaign(a.config, a.runs, backend, a.duration, progress=not a.no_progress)
    except KeyboardInterrupt:
        print("navig8 campaign: interrupted (no campaign.json written)", file=sys.stderr)
        return 130
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "campaign.json").write_text(json.dumps(rec, indent=2) + "\n")
    if not a.no_plots:
        plot_campaign(rec, a.out)
    f = rec["failures"]
    print(f"navig8 campaign: {rec['runs']} runs, {rec['flown']} ok; failures: diverged {f['diverged']}, "
          f"failsafe {f['failsafe']}, exception {f['exception']}; {a.out}/campaign.json")
    print("  RMSE percentiles 50/90/99: " + "; ".join(
        f"{ax} " + "/".join("-" if v is None else f"{v:.4g}" for v in p.values())
        for ax, p in rec["rmse_percentiles"].items()))
    if rec["within_nominal"] is not None:
        print(f"  within {rec['within']:g}x nominal: {100 * rec['within_nominal']:.1f} % of runs")
    return 0
