"""Where each lockstep step's wall time goes, inside the real processes.

``bench/loop.py`` gives the real-time factor and each process's CPU per step; this tool splits
the step. It flies ``bench/loop.py``'s flight (its flight card, default telemetry, ``--duration``
seconds of path) with both processes started under this script, which wraps the methods a step
calls with wall-clock timers (nothing is re-implemented: the timed code is the shipped code):

* autopilot: decoding the plant's sample (``SimLink.poll``), the estimate, the vehicle state
  machine, the controller, the answer (``send_actuators``), then, off the lockstep path, the
  EKF's next delayed step (``advance_ahead``) and the rest of the step (telemetry, services,
  flush); the sum of the first five is the autopilot's share of the critical path;
* plant: its turnaround, from the autopilot's answer read to the next sample sent.

It writes JSON (median, mean and 90th percentile of each stage over the steps of the path's
middle) and prints a table. Timers cost ~1 µs each; the flight itself is unchanged.

Usage::

    python bench/loop_stages.py [--duration S] [--out bench/results/loop_stages.json]
"""

from __future__ import annotations

import argparse
import atexit
import json
import runpy
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve()
AP_STAGES = ("decode", "estimate", "vehicle", "control", "send", "advance_ahead", "step_total")
CRITICAL = ("decode", "estimate", "vehicle", "control", "send")


def _timed(owner, name: str, sink: dict, key: str, pc=time.perf_counter_ns) -> None:
    f = getattr(owner, name)

    def wrapper(*a, **k):
        t = pc()
        try:
            return f(*a, **k)
        finally:
            sink[key] = sink.get(key, 0) + pc() - t

    setattr(owner, name, wrapper)


def _serve_autopilot(out: str, argv: list[str]) -> None:
    import autopilot.app as app
    from autopilot.commander.vehicle import Vehicle
    from autopilot.core import FlightCore
    from autopilot.mavlink.simlink import SimLink

    cur: dict = {}
    rows: list = []
    for owner, name, key in ((SimLink, "poll", "decode"), (FlightCore, "estimate", "estimate"),
                             (Vehicle, "step", "vehicle"), (FlightCore, "control", "control"),
                             (SimLink, "send_actuators", "send"),
                             (FlightCore, "advance_ahead", "advance_ahead")):
        _timed(owner, name, cur, key)
    step = app.Autopilot._step

    def timed_step(self, frame, restarted, pc=time.perf_counter_ns):
        t = pc()
        step(self, frame, restarted)
        cur["step_total"] = pc() - t
        rows.append([cur.get(k, 0) / 1000.0 for k in AP_STAGES])
        cur.clear()  # the next sample's decode counts toward the next step

    app.Autopilot._step = timed_step
    atexit.register(lambda: Path(out).write_text(json.dumps({"stages": AP_STAGES, "rows": rows})))
    sys.argv = ["autopilot", *argv]
    runpy.run_module("autopilot", run_name="__main__", alter_sys=True)


def _serve_plant(out: str, argv: list[str]) -> None:
    import sitl.link as link

    rows: list = []
    mark: dict = {}
    exchange, receive = link.HilServer._exchange, link.HilServer._receive

    def timed_exchange(self, frame, packets, pc=time.perf_counter_ns):
        if "reply" in mark:
            rows.append((pc() - mark.pop("reply")) / 1000.0)
        return exchange(self, frame, packets)

    def timed_receive(self, timeout_s, want_time_us, pc=time.perf_counter_ns):
        had = self._reply
        receive(self, timeout_s, want_time_us)
        if had is None and self._reply is not None:
            mark["reply"] = pc()

    link.HilServer._exchange, link.HilServer._receive = timed_exchange, timed_receive
    atexit.register(lambda: Path(out).write_text(json.dumps({"rows": rows})))
    sys.argv = ["sitl", *argv]
    runpy.run_module("sitl", run_name="__main__", alter_sys=True)


def _summary(values: list[float]) -> dict:
    v = sorted(values)
    return {"median_us": statistics.median(v), "mean_us": statistics.fmean(v),
            "p90_us": v[int(0.9 * (len(v) - 1))]}


def measure(duration_s: float, tmp: Path) -> dict:
    from gcs_scripts.flight.launch import SitlPair

    loop = runpy.run_path(str(HERE.parent / "loop.py"), run_name="bench_loop")  # its flight, run below

    ap_out, pl_out = tmp / "ap.json", tmp / "plant.json"
    init = SitlPair.__init__

    def wrapped_init(self, *a, **k):
        init(self, *a, **k)
        self.autopilot_argv[1:3] = [str(HERE), "_autopilot", str(ap_out)]
        self.sitl_argv[1:3] = [str(HERE), "_plant", str(pl_out)]

    SitlPair.__init__ = wrapped_init
    try:
        result = loop["run"](duration_s=duration_s, wind="none", seed=1, param_repeats=1, truth_log=False)
    finally:
        SitlPair.__init__ = init
    ap = json.loads(ap_out.read_text())
    rows = ap["rows"]
    mid = rows[len(rows) // 4: 3 * len(rows) // 4] or rows  # the path's middle, clear of take-off and landing
    stages = {name: _summary([r[i] for r in mid]) for i, name in enumerate(AP_STAGES)}
    crit = [sum(r[AP_STAGES.index(k)] for k in CRITICAL) for r in mid]
    plant = json.loads(pl_out.read_text())["rows"]
    plant_mid = plant[len(plant) // 4: 3 * len(plant) // 4] or plant
    return {"benchmark": "loop_stages", "path_s": duration_s, "real_time_factor": result["realtime_factor"],
            "wall_us_per_step": result["per_step"]["wall_us"], "autopilot": stages,
            "autopilot_critical_path": _summary(crit), "plant_turnaround": _summary(plant_mid),
            "note": "wall-clock stage times inside the real processes, the middle half of the flight's steps"}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (["_autopilot"], ["_plant"]):
        (_serve_autopilot if argv[0] == "_autopilot" else _serve_plant)(argv[1], argv[2:])
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=40.0, metavar="S", help="path time (default 40 s)")
    ap.add_argument("--out", type=Path, default=HERE.parent / "results" / "loop_stages.json")
    args = ap.parse_args(argv)
    import tempfile

    with tempfile.TemporaryDirectory(prefix="navig8-stages-") as tmp:
        res = measure(args.duration, Path(tmp))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2))
    print(f"lockstep step, paper path {args.duration:g} s: {res['real_time_factor']:.2f}x, "
          f"{res['wall_us_per_step']:.0f} us wall per step")
    print(f"  {'stage':22s} {'median':>8s} {'mean':>8s} {'p90':>8s}  [us]")
    for name, s in [*res["autopilot"].items(), ("autopilot critical", res["autopilot_critical_path"]),
                    ("plant turnaround", res["plant_turnaround"])]:
        print(f"  {name:22s} {s['median_us']:8.1f} {s['mean_us']:8.1f} {s['p90_us']:8.1f}")
    print(f"JSON: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
