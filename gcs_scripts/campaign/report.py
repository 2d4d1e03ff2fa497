"""A campaign's report: failures by kind, RMSE percentiles, worst cases, margins, plots (design.md §7.4).

``campaign.json`` holds only what the flights decide (no wall times), so the same campaign gives
the same file bit for bit on any backend and worker count:

- ``runs`` (number of runs), ``flown`` (ended ok), ``failures`` {diverged, failsafe, exception,
  total, rate} and ``outcomes`` (count per exact outcome): ``failsafe`` counts ``failsafe:<kind>``,
  ``exception`` both ``exception:<Type>`` flights and jobs that failed twice;
- ``rmse_percentiles`` {axis: {"50", "90", "99"}} over the runs that ended ok (linear interpolation);
- ``nominal`` (mean RMSE of the nominal plant on the nominal seeds, when configured) and
  ``within_nominal`` (the fraction of runs ok with every axis within ``within`` × nominal);
- ``worst``: failures first (run order), then the ok runs by their largest RMSE ratio to paper
  Table 4, each with the ``navig8 fly`` command that reproduces it;
- ``margins`` (one-at-a-time campaigns): per entry, the sampled range around nominal over which
  every run stayed within ``within`` × nominal, the first sampled value outside, the first failure;
- ``flights``: every run's sampled values, outcome, RMSE and max |error|.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_scripts.analysis.scoring import AXES, PAPER_TABLE4_RMSE
from gcs_scripts.batch.executor import JobResult
from gcs_scripts.campaign.config import Campaign

__all__ = ["summarise", "failure_kind", "plot_campaign"]


def failure_kind(r: JobResult) -> str | None:
    """None for an ok flight, else diverged | failsafe | exception."""
    if not r.ok:
        return "exception"
    out = r.value["outcome"]
    if out == "ok":
        return None
    if out.startswith("failsafe"):
        return "failsafe"
    if out.startswith("exception"):
        return "exception"
    return "diverged"


def _outcome(r: JobResult) -> str:
    return r.value["outcome"] if r.ok else f"failed: {r.error}"


def _ratio_t4(rmse: dict) -> float:
    return max(rmse[a] / PAPER_TABLE4_RMSE[a] for a in AXES)


def _within(r: JobResult, nominal: dict | None, factor: float) -> bool | None:
    if nominal is None:
        return None
    if failure_kind(r) is not None or any(r.value["rmse"][a] is None for a in AXES):
        return False
    return all(r.value["rmse"][a] <= factor * nominal[a] for a in AXES)


def _margins(c: Campaign, sampled: list[dict], results: list[JobResult], within: list) -> dict:
    out = {}
    for e in c.entries:
        key = f"{e.kind}.{e.name}"
        ref = 1.0 if e.how == "factor" else (e.base[0] if e.base else float(e.args[0]))
        pts = sorted((s[key][e.how], w, failure_kind(r))
                     for s, r, w in zip(sampled, results, within) if key in s)
        side = {}
        for label, seq in (("up", [p for p in pts if p[0] >= ref]), ("down", [p for p in reversed(pts)
                                                                            if p[0] < ref])):
            last_in = first_out = first_fail = None
            for v, w, fail in seq:
                if first_out is None and w:
                    last_in = v
                elif first_out is None:
                    first_out = v
                if fail and first_fail is None:
                    first_fail = v
            side[label] = {"within": last_in, "first_outside": first_out, "first_failure": first_fail}
        out[key] = {"how": e.how, "nominal": ref, "runs": len(pts), **side}
    return out


def summarise(c: Campaign, jobs, sampled: list[dict], results: list[JobResult],
              nominal_results: list[JobResult]) -> dict:
    """The campaign.json record (deterministic: depends only on the flights)."""
    kinds = [failure_kind(r) for r in results]
    fails = {k: sum(1 for x in kinds if x == k) for k in ("diverged", "failsafe", "exception")}
    total = sum(fails.values())
    outcomes: dict[str, int] = {}
    for r in results:
        o = _outcome(r)
        outcomes[o] = outcomes.get(o, 0) + 1
    ok_runs = [r for r, k in zip(results, kinds) if k is None]
    pct = {}
    for a in AXES:
        vals = np.array([r.value["rmse"][a] for r in ok_runs if r.value["rmse"][a] is not None])
        pct[a] = ({q: float(np.percentile(vals, float(q))) for q in ("50", "90", "99")} if len(vals)
                  else {q: None for q in ("50", "90", "99")})
    nominal = None
    nominal_ok = [r for r in nominal_results if failure_kind(r) is None]
    if nominal_ok:
        nominal = {a: float(np.mean([r.value["rmse"][a] for r in nominal_ok])) for a in AXES}
    within = [_within(r, nominal, c.within) for r in results]
    flights = []
    for i, (j, s, r, w) in enumerate(zip(jobs, sampled, results, within)):
        flights.append({"run": i, "seed": j.seed, "wind": j.wind, "plant": list(j.plant), "sim": list(j.sim),
                        "sampled": s, "outcome": _outcome(r), "failure": kinds[i],
                        "rmse": r.value["rmse"] if r.ok else None,
                        "max_abs_error": r.value["max_abs_error"] if r.ok else None,
                        "within_nominal": w, "command": j.command()})
    failed = [f for f in flights if f["failure"]]
    flown = sorted((f for f in flights if not f["failure"] and None not in f["rmse"].values()),
                   key=lambda f: -_ratio_t4(f["rmse"]))
    worst = [{"run": f["run"], "outcome": f["outcome"], "rmse": f["rmse"],
              "max_ratio_table4": (_ratio_t4(f["rmse"]) if f["rmse"] and None not in f["rmse"].values()
                                   else None),
              "command": f["command"]} for f in (failed + flown)[: c.worst]]
    rec = {
        "config": c.path, "campaign_seed": c.seed, "mode": c.mode, "case": c.case, "duration_s": c.duration_s,
        "feedback": c.feedback, "runs": len(results), "flown": len(ok_runs),
        "failures": {**fails, "total": total, "rate": total / len(results) if results else math.nan},
        "outcomes": dict(sorted(outcomes.items())),
        "rmse_percentiles": pct,
        "nominal": ({"seeds": list(c.nominal_seeds), "wind": c.nominal_wind, "rmse": nominal}
                    if c.nominal_seeds else None),
        "within": c.within,
        "within_nominal": ((sum(1 for w in within if w) / len(within)) if nominal is not None and within
                           else None),
        "worst": worst,
        "margins": _margins(c, sampled, results, within) if c.mode == "one-at-a-time" else None,
        "flights": flights,
    }
    return rec


def plot_campaign(rec: dict, out_dir) -> list:
    """campaign_hist.png (RMSE histograms per axis) and campaign_box.png (RMSE / Table 4 box plots)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [f for f in rec["flights"] if not f["failure"] and None not in f["rmse"].values()]
    paths = []
    fig, axs = plt.subplots(1, len(AXES), figsize=(15, 3.2))
    for ax, a in zip(axs, AXES):
        vals = [f["rmse"][a] for f in ok]
        if vals:
            ax.hist(vals, bins=min(30, max(5, len(vals) // 4)), color="C0", alpha=0.8)
        ax.axvline(PAPER_TABLE4_RMSE[a], color="C3", ls="--", label="Table 4")
        if rec.get("nominal") and rec["nominal"]["rmse"]:
            ax.axvline(rec["nominal"]["rmse"][a], color="k", ls=":", label="nominal")
        ax.set_title(f"{a} RMSE [{'m' if a in 'xyz' else 'rad'}]", fontsize=9)
        ax.tick_params(labelsize=7)
    axs[0].legend(fontsize=7)
    fig.suptitle(f"{rec['runs']} runs, {rec['failures']['total']} failures ({rec['config']})", fontsize=9)
    fig.tight_layout()
    p = out_dir / "campaign_hist.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    paths.append(p)
    fig, ax = plt.subplots(figsize=(6.4, 4))
    data = [[f["rmse"][a] / PAPER_TABLE4_RMSE[a] for f in ok] or [math.nan] for a in AXES]
    ax.boxplot(data, whis=(1, 99))
    ax.set_xticks(range(1, len(AXES) + 1), AXES)
    ax.axhline(1.0, color="C3", ls="--", lw=1)
    ax.set_yscale("log")
    ax.set_ylabel("RMSE / paper Table 4")
    ax.set_title("per-axis RMSE over the campaign (whiskers 1-99 %)", fontsize=9)
    fig.tight_layout()
    p = out_dir / "campaign_box.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    paths.append(p)
    return paths
