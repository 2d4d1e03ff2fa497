"""The in-process RMSE table of docs/results.md: paper Table 4 against our flights (in-process), seed 1.

    python bench/results_table.py [--out bench/results/results_table.json]

Flies the paper path (150 s) in-process for each configuration below and prints a Markdown
table; the UDP (two-process) figures come from ``navig8 fly paper --wind paper``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import yaml

from gcs_scripts.analysis.flight_record import from_inprocess
from gcs_scripts.analysis.scoring import AXES, PAPER_TABLE4_RMSE, score_flight
from gcs_scripts.flight.inprocess import fly_in_process

#: the paper's control law with its Table 2 gains (params/paper-table2.yaml)
PAPER = {k: float(v) for k, v in yaml.safe_load(
    (Path(__file__).resolve().parent.parent / "params" / "paper-table2.yaml").read_text()).items()}

RUNS = [
    ("Test 1, no wind, truth, paper profile (NDI + network, Table 2)", "none", "truth", PAPER),
    ("Test 2, wind, truth, paper profile", "paper", "truth", PAPER),
    ("Test 2, wind, EKF, paper profile", "paper", "ekf", PAPER),
    ("Test 2, wind, EKF, paper profile, network off", "paper", "ekf", {**PAPER, "NI_NN_EN": 0}),
    ("Test 1, no wind, EKF, INDI lateral (default)", "none", "ekf", {}),
    ("Test 2, wind, EKF, INDI lateral (default)", "paper", "ekf", {}),
    ("Test 2, wind, truth, INDI lateral (default)", "paper", "truth", {}),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench/results/results_table.json"))
    args = ap.parse_args(argv)
    rows = [("paper Table 4 (Test 2, wind)", PAPER_TABLE4_RMSE)]
    for label, wind, fb, ov in RUNS:
        s = score_flight(from_inprocess(fly_in_process("paper", wind=wind, feedback=fb, seed=1,
                                                       param_overrides=ov)))
        rows.append((label, s.rmse))
        print(label, {k: round(v, 4) for k, v in s.rmse.items()}, flush=True)
    print("\n| run | " + " | ".join(AXES) + " |\n|---|" + "---|" * len(AXES))
    for label, r in rows:
        print(f"| {label} | " + " | ".join(f"{r[k]:.4f}" for k in AXES) + " |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps([{"run": lbl, "rmse": r} for lbl, r in rows], indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
