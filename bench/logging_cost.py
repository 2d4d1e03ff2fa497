"""What flight logging costs the lockstep loop (design.md §6.4): steps per second with and
without the ULog logger, side by side in one run.

Two :class:`autopilot.app.Autopilot` processes' worth of code in this one process (sockets on
ephemeral loopback ports, no ground station), each stepped by its own in-process plant
(:class:`sitl.plant.Plant`, seed 1, no wind) through the loop's real step
(:meth:`autopilot.loop.Lockstep._step`: estimate, vehicle, control, telemetry, flush, the logger):
one with ``--log-dir`` set (logging), one without. Both align, arm, take off to 2 m and hover;
then they are stepped in alternating blocks (``--block`` steps each, the order swapped every
round) for ``--duration`` seconds of vehicle time, so machine-load changes hit both alike. The
wall time of the blocks gives steps per second for each (``slowdown`` from the totals), and each
round's time with logging over its time without gives ``slowdown_median_round`` (the median
over the rounds: a load spike during one block moves it least; the pass criterion); the time
spent inside the logger's own ``step`` is timed too. The two flights must stay bit-identical
(logging never feeds back): the plants' final states are compared.

Writes ``bench/results/logging.json`` (``--out``). Requirement: logging costs under 5 %. (Named
``logging_cost.py``, not ``logging.py``: run as ``python bench/X.py``, a ``bench/logging.py`` would
shadow the standard library's ``logging`` for every script in bench/.)

Usage::

    python bench/logging_cost.py [--duration S] [--block N] [--out PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(os.path.dirname(os.path.abspath(__file__))).parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from autopilot.app import Autopilot, AutopilotConfig, mag_field_from_ned  # noqa: E402
from autopilot.model.geo import Home  # noqa: E402
from autopilot.model.sim_config import DEFAULT_SIM_PATH, load_sim_config  # noqa: E402
from sitl.plant import Plant  # noqa: E402

#: Requirement: logging slows the loop by less than this fraction.
MAX_SLOWDOWN = 0.05


def _config(tmp: Path, name: str, log_dir: Path | None) -> AutopilotConfig:
    sim = load_sim_config(DEFAULT_SIM_PATH)
    h = sim["home"]
    params = tmp / f"{name}.yaml"
    params.write_text("{}\n")
    return AutopilotConfig(
        sim_bind=("127.0.0.1", 0), gcs_bind=("127.0.0.1", 0), gcs_remote=None, api_bind=("127.0.0.1", 0),
        api_remote=None, sysid=1, params_path=params, airframe_path=ROOT / "params" / "navig8.yaml",
        home=Home(float(h["lat_deg"]), float(h["lon_deg"]), float(h["alt_m"])),
        mag_field_W=mag_field_from_ned(np.asarray(sim["sensors"]["mag_field_ned"], dtype=float)),
        imu_rate_hz=float(sim["link"]["imu_rate_hz"]), feedback="ekf", speed_hint=1.0, sim_timeout_s=None,
        signing_key=None, persist=False, log_dir=log_dir)


class Rig:
    """One autopilot stepped by one plant."""

    def __init__(self, cfg: AutopilotConfig):
        self.ap = Autopilot(cfg)
        self.plant = Plant.from_config(wind_name="none", seed=1)
        self.plant.reset()
        self.frame = self.plant.frame()
        self.logger_s = 0.0
        log = self.ap.flight_log
        inner = log.step

        def timed(*a):
            t0 = time.perf_counter()
            inner(*a)
            self.logger_s += time.perf_counter() - t0

        log.step = timed

    def step(self, n: int = 1) -> None:
        ap, plant = self.ap, self.plant
        for _ in range(n):
            ap._step(self.frame, False)
            self.frame = plant.step(ap.core.last.cmd)

    def fly_to_hover(self) -> None:
        v = self.ap.vehicle
        for _ in range(3000):
            self.step()
            if not v.prearm_failures():
                break
        else:
            raise RuntimeError(f"not ready to arm: {v.prearm_failures()}")
        t = self.frame.time_us
        assert v.arm(t) == 0, "arming refused"
        assert v.takeoff(2.0) == 0, "takeoff refused"
        self.step(800)  # 8 s: the climb and settling into the hover

    def close(self) -> None:
        self.ap.close()


def run(duration_s: float, block: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="navig8-logbench-") as tmp_s:
        tmp = Path(tmp_s)
        on = Rig(_config(tmp, "on", tmp / "logs"))
        off = Rig(_config(tmp, "off", None))
        try:
            for r in (on, off):
                r.fly_to_hover()
            assert on.ap.flight_log.active and not off.ap.flight_log.active
            on.logger_s = 0.0
            wall = {"on": 0.0, "off": 0.0}
            ratios = []
            steps = 0
            rounds = int(round(duration_s * 100 / block))
            for k in range(rounds):
                order = (("on", on), ("off", off)) if k % 2 == 0 else (("off", off), ("on", on))
                dt = {}
                for name, rig in order:
                    t0 = time.perf_counter()
                    rig.step(block)
                    dt[name] = time.perf_counter() - t0
                    wall[name] += dt[name]
                ratios.append(dt["on"] / dt["off"])
                steps += block
            a, b = on.plant.state, off.plant.state
            fields = ("pos_W", "vel_W", "q_WB", "omega_B")
            same = all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields)
            same = same and a.actuators == b.actuators
            size = on.ap.flight_log.path.stat().st_size if on.ap.flight_log.path else 0
            on.ap.flight_log.close()
            sps_on, sps_off = steps / wall["on"], steps / wall["off"]
            return {
                "steps": steps,
                "vehicle_s": steps / 100.0,
                "steps_per_s_logging": round(sps_on, 1),
                "steps_per_s_no_logging": round(sps_off, 1),
                "slowdown": round(1.0 - sps_on / sps_off, 4),
                "slowdown_median_round": round(float(np.median(ratios)) - 1.0, 4),
                "logger_us_per_step": round(1e6 * on.logger_s / steps, 1),
                "step_us_no_logging": round(1e6 * wall["off"] / steps, 1),
                "log_bytes_so_far": size,
                "log_bytes_per_vehicle_s": round(size / (steps / 100.0 + 8.0)),
                "flights_identical": bool(same),
                "requirement_max_slowdown": MAX_SLOWDOWN,
                "ok": bool(float(np.median(ratios)) - 1.0 < MAX_SLOWDOWN and same),
                "block": block,
                "python": platform.python_version(),
                "machine": platform.machine(),
            }
        finally:
            on.close()
            off.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=40.0, metavar="S",
                    help="vehicle seconds measured (default 40)")
    ap.add_argument("--block", type=int, default=50, help="steps per block (default 50)")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "logging.json")
    args = ap.parse_args(argv)
    res = run(args.duration, args.block)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))
    print(f"wrote {args.out}")
    return 0 if res["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
