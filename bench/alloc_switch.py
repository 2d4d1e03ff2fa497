"""NI_ALLOC_MODE switched mid-path over MAVLink (design.md §4.8): the paper flight over UDP
(paper wind, EKF, seed 1; both processes, as ``navig8 fly paper``), once with the default mode 0
throughout (the nominal) and once with PARAM_SET NI_ALLOC_MODE sent by the script at given path
times (default 0 → 2 at 40 s, 2 → 1 at 80 s, 1 → 0 at 120 s). Scores both against the plant's
truth log and reports each axis' max error of the switching flight over the nominal one's.
Requirement: at most 2 on every axis.

The switch is sent while the setpoint stream runs ahead of the vehicle clock (the script waits
on the vehicle clock to the switch time, sends PARAM_SET and waits for its echo, then carries on
waiting to the end of the path), so the path flown is the same in both flights.

Usage::

    python bench/alloc_switch.py [--switch T:MODE ...] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(os.path.dirname(os.path.abspath(__file__))).parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from gcs_scripts.flight import plan as plan_mod  # noqa: E402
from gcs_scripts.flight.cases import run_case  # noqa: E402
from gcs_scripts.flight.launch import SitlPair  # noqa: E402
from gcs_scripts.flight.plan import FlightPlan  # noqa: E402


def fly(switches: list[tuple[float, int]], workdir: Path, tag: str) -> dict:
    """One UDP paper flight with ``switches`` [(path time s, mode)] sent over MAVLink."""
    original = plan_mod.wait_stream
    sent = []

    def wait_stream(vehicle, start_ms, end_ms, *, description, progress_every_s=10.0, mode="OFFBOARD"):
        if not description.endswith(" path"):
            return original(vehicle, start_ms, end_ms, description=description,
                            progress_every_s=progress_every_s, mode=mode)
        t0 = start_ms
        for t_s, m in switches:
            at = start_ms + int(round(t_s * 1000.0))
            original(vehicle, t0, at, description=description, progress_every_s=1e9, mode=mode)
            echoed = vehicle.set_param("NI_ALLOC_MODE", m)
            sent.append({"path_t_s": t_s, "mode": m, "echo": echoed,
                         "vehicle_t_s": (vehicle.time_boot_ms or 0) / 1000.0 - start_ms / 1000.0})
            t0 = at
        return original(vehicle, t0, end_ms, description=description, progress_every_s=1e9, mode=mode)

    truth = workdir / f"truth-{tag}.csv"
    plan_mod.wait_stream = wait_stream
    try:
        pair = SitlPair(wind="paper", seed=1, speed="max", feedback="ekf", params_values={}, truth_log=truth)
        with pair:
            res = run_case("paper", connect_str=pair.api_connect, timeout_s=300.0, plan=FlightPlan(),
                           truth_csv=str(truth), progress=None)
    finally:
        plan_mod.wait_stream = original
    return {"rmse": dict(res.score.rmse), "max_abs_error": dict(res.score.max_abs_error),
            "truth_source": res.truth_source, "switches": sent}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--switch", action="append", default=None, metavar="T:MODE",
                    help="path time [s] and mode (repeatable; default 40:2 80:1 120:0)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "alloc_switch.json")
    args = ap.parse_args(argv)
    specs = args.switch or ["40:2", "80:1", "120:0"]
    switches = [(float(s.split(":")[0]), int(s.split(":")[1])) for s in specs]
    report = {"load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as d:
        report["nominal"] = fly([], Path(d), "nominal")
        report["switching"] = fly(switches, Path(d), "switching")
    nom, sw = report["nominal"]["max_abs_error"], report["switching"]["max_abs_error"]
    report["max_error_ratio"] = {k: sw[k] / nom[k] for k in nom}
    report["pass"] = all(v <= 2.0 for v in report["max_error_ratio"].values())
    report["load_after"] = os.getloadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0 if report["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
