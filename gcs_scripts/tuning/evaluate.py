"""One tuner evaluation: a gain vector flown on fixed seeds (and perturbed plants), averaged (design.md §7.2).

Common random numbers: every individual flies the same seeds (and, with ``--robust``, the same
plant perturbations), so two gain vectors are compared on identical sensor noise and wind. The
objectives are the means of each flight's ITAE and ISE (:mod:`gcs_scripts.analysis.objectives`).
A flight that does not end ``ok`` (diverged, failsafe, exception, or a job that failed twice)
gives the individual the objectives :data:`PENALTY`; with the constraint on, the constraint
value is the largest fraction of saturated steps over its flights (feasible: 0), 1 for a failed
flight.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_scripts.batch.executor import JobResult
from gcs_scripts.batch.jobs import FlightJob

__all__ = ["EvalSpec", "ROBUST_PLANTS", "PENALTY", "jobs_for", "combine", "f32"]

#: Objectives of an individual with a flight that did not end ok (far above any flown value).
PENALTY = 1e12

#: The plant perturbations of ``--robust`` (plant-only, the autopilot's model stays nominal),
#: each flown on every seed besides the nominal plant: well inside the margins of design.md §7.1
#: (heavier, weaker rotors, slower motors and servos, more inertia).
ROBUST_PLANTS: tuple[tuple[str, ...], ...] = (
    ("mass=x1.2",),
    ("C_T=x0.8",),
    ("motor_tau=x1.5", "servo_tau=x1.5"),
    ("inertia=x1.5",),
)


def f32(x: float) -> float:
    """The float32 value a parameter holds (the store keeps REAL32, as MAVLink does)."""
    return float(np.float32(x))


@dataclass(frozen=True)
class EvalSpec:
    """What every evaluation flies besides the gains."""

    names: tuple[str, ...]
    case: str = "paper"
    wind: str = "paper"
    feedback: str = "ekf"
    seeds: tuple[int, ...] = (1,)
    duration_s: float | None = None
    params_path: str | None = None
    robust: bool = False

    def plants(self) -> tuple[tuple[str, ...], ...]:
        return ((),) + ROBUST_PLANTS if self.robust else ((),)


def jobs_for(spec: EvalSpec, x: Sequence[float]) -> list[FlightJob]:
    """The flights of one gain vector ``x`` (order of ``spec.names``): seeds × plants."""
    overrides = tuple((n, f32(v)) for n, v in zip(spec.names, x))
    # resolved here, in the client: a worker's working directory may be another one
    params = str(Path(spec.params_path).resolve()) if spec.params_path else None
    return [FlightJob(case=spec.case, wind=spec.wind, feedback=spec.feedback, seed=s,
                      duration_s=spec.duration_s, params_path=params, param_overrides=overrides,
                      plant=p)
            for s in spec.seeds for p in spec.plants()]


def combine(results: Sequence[JobResult]) -> tuple[float, float, float, bool]:
    """(ITAE, ISE, constraint, all ok) of one individual's flights."""
    ok = all(r.ok and r.value["outcome"] == "ok" and r.value["itae"] is not None for r in results)
    if not ok:
        return PENALTY, PENALTY, 1.0, False
    itae = float(np.mean([r.value["itae"] for r in results]))
    ise = float(np.mean([r.value["ise"] for r in results]))
    sat = max(r.value["saturated_steps"] / max(1, r.value["n_samples"]) for r in results)
    return itae, ise, float(sat), True
