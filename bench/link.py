"""Simulator-link benchmark (design.md §6.1): µs per step on each end of the lockstep link.

1. Codec only (no sockets): the plant's encode + pack of one step (fix every other step,
   truth, HIL_SENSOR) and decode of the answer; the autopilot's parse + decode of the step
   and encode + pack of its answer.
2. Two processes over loopback UDP: the real ``python -m sitl`` (hovering at the trim) and
   :class:`autopilot.mavlink.simlink.SimLink` answering with the trim command and nothing
   else: wall time per step (the link's ceiling on the real-time factor), CPU per step of
   the autopilot end (poll + decode + answer, sockets included) and of the plant process
   (physics + sensors + link).

Usage::

    python bench/link.py [--out bench/results/link.json] [--steps N]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

from autopilot.mavlink.framing import WireParser, new_parser, pack
from autopilot.mavlink.hil_codec import HilCodec, decode_actuators, encode_actuators
from autopilot.mavlink.simlink import SimLink
from autopilot.model import frames
from autopilot.model.datatypes import (
    ActuatorCommand,
    BaroSample,
    ImuSample,
    MagSample,
    PositionFix,
    SensorFrame,
    TruthState,
)
from autopilot.model.geo import Home

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
from e2e_util import start_sitl  # noqa: E402

HOME = Home(51.0784, -114.1340, 1111.0)
WARMUP = 300


def _frames() -> list[SensorFrame]:
    t = 10_000
    truth = TruthState(t, np.array([3.2, -1.7, 2.4]), np.array([0.5, -0.25, 0.1]),
                       frames.quat_from_euler(0.1, -0.2, 0.7), np.array([0.01, -0.3, 0.2]),
                       np.array([0.2, 0.1, -0.4]))
    out = []
    for k in range(2):   # the fix and the baro every other step, as at the defaults
        out.append(SensorFrame(t, ImuSample(t, np.array([0.01, 0.02, 0.03]), np.array([0.3, -0.2, 9.81])),
                               MagSample(t, np.array([0.21, 0.02, -0.43])),
                               BaroSample(t, 2.4, 1000.1) if k == 0 else None,
                               PositionFix(0, np.array([3.19, -1.69, 2.41]), np.full(3, 1e-4))
                               if k == 0 else None,
                               None, truth))
    return out


def codec_us(n: int) -> dict:
    codec = HilCodec(HOME)
    fr = _frames()
    ptx, atx = new_parser(1, 51), new_parser(1, 1)
    arx, prx = WireParser(new_parser(0, 0)), WireParser(new_parser(0, 0))
    cmd = ActuatorCommand(10_000, 0.6, 0.3, 0.6, 0.01, -0.01, True)
    t0 = time.thread_time()
    for i in range(n):
        b"".join(pack(ptx, m) for m in codec.encode_frame(fr[i % 2], 1.0))
    plant_enc = (time.thread_time() - t0) / n * 1e6
    data = [b"".join(pack(ptx, m) for m in codec.encode_frame(f, 1.0)) for f in fr]
    t0 = time.thread_time()
    for i in range(n):
        msgs, _ = arx.parse(data[i % 2])
        truth = fix = None
        for m in msgs:
            kind = m.get_type()
            if kind == "HIL_STATE_QUATERNION":
                truth = codec.decode_truth(m)
            elif kind == "VISION_POSITION_ESTIMATE":
                fix = m
            elif kind == "HIL_SENSOR":
                codec.decode_frame(m, fix, None, truth)
    ap_dec = (time.thread_time() - t0) / n * 1e6
    t0 = time.thread_time()
    for _ in range(n):
        answer = pack(atx, encode_actuators(cmd))
    ap_enc = (time.thread_time() - t0) / n * 1e6
    t0 = time.thread_time()
    for _ in range(n):
        decode_actuators(prx.parse(answer)[0][0])
    plant_dec = (time.thread_time() - t0) / n * 1e6
    return {"plant_encode_us": plant_enc, "plant_decode_us": plant_dec,
            "plant_total_us": plant_enc + plant_dec, "autopilot_decode_us": ap_dec,
            "autopilot_encode_us": ap_enc, "autopilot_total_us": ap_dec + ap_enc}


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def loop_us(n: int) -> dict:
    with SimLink("127.0.0.1", 0, home=HOME) as link:
        proc, _ = start_sitl(link.port, ["--initial", "hover:0,0,5"])
        with proc:
            line = proc.wait_for_line(r"initial hover trim").string
            rx = r"w1=(\S+) tail=(\S+) w3=(\S+) a1=(\S+) a3=(\S+)"
            trim = [float(v) for v in re.search(rx, line).groups()]
            k = 0
            ap_cpu = 0.0
            while k < n + WARMUP:
                c0 = time.thread_time()
                step = link.poll(1.0)
                link.heartbeat(time.monotonic())
                if step is None:
                    continue
                if k == WARMUP:
                    w0, ap_cpu, p0 = time.perf_counter(), 0.0, _cpu_s(proc.popen.pid)
                link.send_actuators(ActuatorCommand(step.frame.time_us, *trim, True))
                ap_cpu += time.thread_time() - c0
                k += 1
            wall = time.perf_counter() - w0
            plant_cpu = _cpu_s(proc.popen.pid) - p0
    step_s = 0.01
    return {"wall_us_per_step": wall / n * 1e6, "realtime_factor": step_s * n / wall,
            "autopilot_end_cpu_us_per_step": ap_cpu / n * 1e6,
            "plant_process_cpu_us_per_step": plant_cpu / n * 1e6}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "link.json"))
    ap.add_argument("--steps", type=int, default=3000)
    args = ap.parse_args()
    res = {"codec": codec_us(args.steps), "two_process_loop": loop_us(args.steps),
           "load_average": os.getloadavg(), "cpus": os.cpu_count()}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
