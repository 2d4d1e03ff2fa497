"""Tracking scores in the paper frames, paper Table 4, and the result JSON (design.md §7).

Errors are actual minus desired in W (x, y, z [m]) and in the paper's ZYX Euler angles
(theta, psi [rad]; psi wrapped to (-pi, pi]). A score is the RMSE and the maximum absolute
error of each over the samples given (the whole path unless a window is chosen).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs_scripts.analysis.flight_record import FlightRecord

__all__ = [
    "AXES",
    "PAPER_TABLE4_RMSE",
    "Score",
    "tracking_errors",
    "score_errors",
    "score_flight",
    "format_table",
    "result_json",
    "write_json",
    "RESULT_KEYS",
]

#: The scored quantities, in the order of paper Table 4.
AXES = ("x", "y", "z", "theta", "psi")
_UNITS = {"x": "m", "y": "m", "z": "m", "theta": "rad", "psi": "rad"}

#: Paper Table 4 (Test 2, wind): RMSE of x, y, z [m], theta, psi [rad] (Taherinezhad &
#: Ramirez-Serrano 2023, §5.2; design.md §7). Published reference data, not a tunable.
PAPER_TABLE4_RMSE: dict[str, float] = {"x": 0.0281, "y": 0.1913, "z": 0.0062, "theta": 0.0082, "psi": 0.0082}

#: The keys of the result JSON, in order.
RESULT_KEYS = (
    "case",
    "transport",
    "feedback",
    "wind",
    "seed",
    "sim_time_s",
    "wall_time_s",
    "real_time_factor",
    "rmse",
    "max_abs_error",
    "saturated_steps",
)


@dataclass(frozen=True)
class Score:
    """RMSE and max |error| per axis (keys :data:`AXES`), over ``n_samples`` samples."""

    rmse: dict[str, float]
    max_abs_error: dict[str, float]
    n_samples: int

    def beats(self, reference: dict[str, float] = PAPER_TABLE4_RMSE) -> dict[str, bool]:
        """Per axis: RMSE <= the reference's."""
        return {k: self.rmse[k] <= reference[k] for k in AXES}


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def tracking_errors(flight: FlightRecord) -> np.ndarray:
    """(N, 5) errors (x, y, z, theta, psi): actual minus desired, psi wrapped."""
    e_pos = flight.pos_W - flight.pos_d_W
    e_theta = flight.euler[:, 1] - flight.euler_d[:, 1]
    e_psi = _wrap(flight.euler[:, 2] - flight.euler_d[:, 2])
    return np.column_stack([e_pos, e_theta, e_psi])


def score_errors(errors: np.ndarray) -> Score:
    """Score an (N, 5) error array (columns :data:`AXES`)."""
    err = np.asarray(errors, dtype=float)
    if err.ndim != 2 or err.shape[1] != len(AXES) or err.shape[0] == 0:
        raise ValueError(f"errors must have shape (N>0, {len(AXES)}), got {err.shape}")
    if not np.all(np.isfinite(err)):
        raise ValueError("errors contain non-finite values")
    rmse = np.sqrt(np.mean(err**2, axis=0))
    mx = np.max(np.abs(err), axis=0)
    return Score(
        rmse={k: float(v) for k, v in zip(AXES, rmse)},
        max_abs_error={k: float(v) for k, v in zip(AXES, mx)},
        n_samples=int(err.shape[0]),
    )


def score_flight(flight: FlightRecord, t_from_s: float | None = 0.0, t_to_s: float | None = None) -> Score:
    """Score a flight over its path window (by default from path time 0 to the end)."""
    return score_errors(tracking_errors(flight.window(t_from_s, t_to_s)))


def format_table(
    score: Score,
    reference: dict[str, float] = PAPER_TABLE4_RMSE,
    label: str = "this flight",
    reference_label: str = "paper Table 4",
) -> str:
    """A plain-text table: RMSE and max |error| per axis beside the reference, with ratios.

    A ratio below 1 means this flight's RMSE is smaller than the reference's.
    """
    head = f"{'':>14} " + " ".join(f"{k + ' [' + _UNITS[k] + ']':>12}" for k in AXES)
    rows = [
        head,
        f"{reference_label:>14} " + " ".join(f"{reference[k]:>12.4f}" for k in AXES),
        f"{label:>14} " + " ".join(f"{score.rmse[k]:>12.4f}" for k in AXES),
        f"{'ratio':>14} " + " ".join(f"{score.rmse[k] / reference[k]:>12.3f}" for k in AXES),
        f"{'max |err|':>14} " + " ".join(f"{score.max_abs_error[k]:>12.4f}" for k in AXES),
        f"{'beats ref':>14} "
        + " ".join(f"{'yes' if v else 'NO':>12}" for v in score.beats(reference).values()),
    ]
    return f"RMSE over {score.n_samples} samples\n" + "\n".join(rows)


def result_json(
    *,
    case: str,
    transport: str,
    feedback: str,
    wind: str,
    seed: int,
    sim_time_s: float,
    wall_time_s: float,
    score: Score,
    saturated_steps: int,
) -> dict:
    """The result record of a flight (``transport`` is "udp" or "in-process")."""
    if transport not in ("udp", "in-process"):
        raise ValueError(f"transport must be 'udp' or 'in-process', got {transport!r}")
    rtf = sim_time_s / wall_time_s if wall_time_s > 0 else math.inf
    return {
        "case": case,
        "transport": transport,
        "feedback": feedback,
        "wind": wind,
        "seed": int(seed),
        "sim_time_s": float(sim_time_s),
        "wall_time_s": float(wall_time_s),
        "real_time_factor": float(rtf),
        "rmse": dict(score.rmse),
        "max_abs_error": dict(score.max_abs_error),
        "saturated_steps": int(saturated_steps),
    }


def write_json(path: str | Path, record: dict) -> Path:
    """Write a result record (keys checked against :data:`RESULT_KEYS`)."""
    missing = [k for k in RESULT_KEYS if k not in record]
    if missing:
        raise ValueError(f"result record lacks {missing}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(record, indent=2, allow_nan=True) + "\n")
    return p
