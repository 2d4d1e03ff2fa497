"""A flight job: a picklable, deterministic in-process flight spec, and what it returns (design.md §7.3).

A :class:`FlightJob` names everything that decides a flight (case, wind, feedback, seed,
duration, parameter values file and overrides, plant perturbations and sim overrides), so the
same job gives the same :func:`run_flight` summary bit for bit in any process on any machine
with the same code. The summary is a plain dict of JSON types (no wall times but
``wall_time_s``, which callers must leave out of identity checks).
"""

from __future__ import annotations

import math
import os
import shlex
import time
from dataclasses import dataclass, field

import numpy as np

from gcs_scripts.analysis import scoring
from gcs_scripts.analysis.flight_record import from_inprocess
from gcs_scripts.analysis.objectives import itae_ise
from gcs_scripts.flight.inprocess import fly_in_process

__all__ = ["FlightJob", "run_flight", "warm_up"]


@dataclass(frozen=True)
class FlightJob:
    """One in-process flight (:func:`gcs_scripts.flight.inprocess.fly_in_process`).

    ``param_overrides`` is a tuple of (NAME, value) pairs, ``plant`` and ``sim`` the plant
    perturbation specs ("mass=x1.2") and sim overrides ("sensors.fix_latency=0.02"), ``faults``
    the injected failures ("motor:2=stuck@60", design.md §3.9); ``tag``
    is free bookkeeping for the caller (never affects the flight).
    """

    case: str = "paper"
    wind: str = "paper"
    feedback: str = "ekf"
    seed: int = 1
    duration_s: float | None = None
    params_path: str | None = None
    param_overrides: tuple[tuple[str, float], ...] = ()
    plant: tuple[str, ...] = ()
    sim: tuple[str, ...] = ()
    tag: str = field(default="", compare=False)
    faults: tuple[str, ...] = ()

    def command(self) -> str:
        """The one-line ``navig8 fly`` command that flies this job (floats by repr: exact)."""
        parts = ["navig8", "fly", self.case, "--in-process", "--wind", self.wind, "--feedback", self.feedback,
                 "--seed", str(self.seed)]
        if self.duration_s is not None:
            parts += ["--duration", repr(float(self.duration_s))]
        if self.params_path:
            parts += ["--params", str(self.params_path)]
        for name, value in self.param_overrides:
            parts += ["--set", f"{name}={float(value)!r}"]
        for spec in self.plant:
            parts += ["--plant", spec]
        for spec in self.sim:
            parts += ["--sim", spec]
        for spec in self.faults:
            parts += ["--fault", spec]
        return shlex.join(parts)


def _finite_or_none(d: dict[str, float]) -> dict[str, float | None]:
    return {k: (float(v) if math.isfinite(v) else None) for k, v in d.items()}


def run_flight(job: FlightJob) -> dict:
    """Fly ``job`` and summarise it: outcome, RMSE and max |error| per axis, ITAE, ISE, saturation.

    ``outcome`` is the flight's own (``ok``, ``failsafe:<kind>``, ``diverged``,
    ``exception:<Type>``; design.md §7.1); a flight that ended early is scored over the samples
    it has. Exceptions before the flight starts (e.g. no hover trim for the perturbed plant)
    propagate: the executor retries, then records the job failed.
    """
    kwargs = {}
    if job.params_path:
        kwargs["params_path"] = job.params_path
    if job.plant:
        kwargs["plant"] = tuple(job.plant)
    if job.sim:
        kwargs["sim_overrides"] = tuple(job.sim)
    if job.faults:
        kwargs["faults"] = tuple(job.faults)
    res = fly_in_process(job.case, wind=job.wind, feedback=job.feedback, seed=job.seed,
                         duration_s=job.duration_s, param_overrides=dict(job.param_overrides), **kwargs)
    errors = scoring.tracking_errors(from_inprocess(res))
    errors = errors[np.all(np.isfinite(errors), axis=1)]
    outcome = res.outcome if errors.size else (res.outcome if res.outcome != "ok" else "diverged")
    rmse = np.sqrt(np.mean(errors**2, axis=0)) if errors.size else np.full(len(scoring.AXES), np.nan)
    mx = np.max(np.abs(errors), axis=0) if errors.size else np.full(len(scoring.AXES), np.nan)
    itae, ise = itae_ise(res.t, errors) if errors.shape[0] >= 2 else (math.inf, math.inf)
    return {
        "outcome": str(outcome),
        "rmse": _finite_or_none(dict(zip(scoring.AXES, rmse.tolist()))),
        "max_abs_error": _finite_or_none(dict(zip(scoring.AXES, mx.tolist()))),
        "itae": itae if math.isfinite(itae) else None,
        "ise": ise if math.isfinite(ise) else None,
        "saturated_steps": int(np.sum(res.saturated)),
        "n_samples": int(errors.shape[0]),
        "wall_time_s": float(res.wall_time_s),
        **({"faults": res.faults, "touchdown": res.touchdown} if job.faults else {}),
    }


def warm_up(job: FlightJob) -> int:
    """Fly ``job`` (a short one), hold the worker 1 s, and return its process id: a benchmark warms
    every worker (imports, numba cache) by repeating a round of these until each pid was seen."""
    run_flight(job)
    time.sleep(1.0)
    return os.getpid()
