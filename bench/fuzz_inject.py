"""Fuzz case: hostile MAV_CMD_INJECT_FAILURE on the GCS and API links (design.md §3.9, §6.3).

``python bench/fuzz.py --inject N`` (or ``python bench/fuzz_inject.py``) starts the pair with
``SYS_FAILURE_EN`` = 0 (its default) and sends N COMMAND_LONG and COMMAND_INT MAV_CMD_INJECT_FAILURE
frames to each ground-station port, from 8 sockets: every param a draw from hostile floats
(NaN, ±inf, ±0, huge, tiny, negative, non-integral) or from the valid unit, type and instance
values, so that many are valid commands. Every ACK must be DENIED (none with the parameter at
0), the processes must live, and the plant must never print ``failure injected``. Counted:
``crashes``, ``acks`` by result, ``injected`` (the plant's lines), ``accepted``.
"""

from __future__ import annotations

import math
import random
import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from autopilot.mavlink.framing import new_parser, pack  # noqa: E402
from autopilot.mavlink.service import mavlink as M  # noqa: E402
from gcs_scripts.flight.launch import SitlPair  # noqa: E402

HOSTILE = (math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e30, -1e30, 1e-30, 0.5, 2.5, 255.0, 256.0,
           2.0**31, 65535.0, 3.4e38)
UNITS = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 100.0, 101.0, 102.0, 103.0, 104.0, 105.0)
TYPES = tuple(float(t) for t in range(9))
INSTANCES = (0.0, 1.0, 2.0, 3.0, 4.0)


def _draw(rng: random.Random, valid: tuple) -> float:
    return rng.choice(valid) if rng.random() < 0.6 else rng.choice(HOSTILE)


def _frames(rng: random.Random, mav, sysid: int, n: int):
    for _ in range(n):
        p = [_draw(rng, UNITS), _draw(rng, TYPES), _draw(rng, INSTANCES)]
        p += [rng.choice(HOSTILE) for _ in range(4)]
        target = (sysid, rng.choice((0, 1)))
        if rng.random() < 0.7:
            conf = rng.choice((0, 1, 255))
            msg = M.MAVLink_command_long_message(*target, M.MAV_CMD_INJECT_FAILURE, conf, *p)
        else:
            msg = M.MAVLink_command_int_message(*target, M.MAV_FRAME_GLOBAL, M.MAV_CMD_INJECT_FAILURE, 0, 0,
                                                p[0], p[1], p[2], p[3], rng.randrange(-2**31, 2**31),
                                                rng.randrange(-2**31, 2**31), p[6])
        yield pack(mav, msg)


def fuzz_inject(packets: int = 2000, seed: int = 1, rate: float = 2000.0) -> dict:
    """The case of the module docstring; returns its counts (``ok`` when nothing went wrong)."""
    rng = random.Random(seed)
    report = {"packets": 0, "crashes": 0, "acks": {}, "accepted": 0, "injected": 0}
    with SitlPair(wind="none", seed=1, speed="max", feedback="ekf", params_values={}) as pair:
        ports = {}
        for link in ("GCS", "API"):
            m = pair.autopilot.wait_for_line(rf"{link} link: udp [^ ]*?:(\d+) ")
            ports[link.lower()] = int(m.group(1))
        socks = []
        for _ in range(8):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            socks.append(s)
        mav = new_parser(245, 190)
        rx = new_parser(245, 190)
        t0 = time.monotonic()
        try:
            for k, data in enumerate(_frames(rng, mav, 1, packets)):
                port = ports["gcs"] if k % 2 else ports["api"]
                try:
                    socks[k % 8].sendto(data, ("127.0.0.1", port))
                    report["packets"] += 1
                except OSError:
                    pass
                if k % 50 == 0:
                    ahead = t0 + k / rate - time.monotonic()
                    if ahead > 0:
                        time.sleep(ahead)
                _drain(socks, rx, report)
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                _drain(socks, rx, report)
                time.sleep(0.05)
        finally:
            for s in socks:
                s.close()
        alive = pair.autopilot.alive() and pair.sitl.alive()
        report["crashes"] = 0 if alive else 1
        report["injected"] = pair.sitl.stdout.count("failure injected")
    report["ok"] = (report["crashes"] == 0 and report["injected"] == 0 and report["accepted"] == 0
                    and set(report["acks"]) <= {"DENIED"})
    return report


def _drain(socks, rx, report) -> None:
    for s in socks:
        while True:
            try:
                data = s.recv(65536)
            except (BlockingIOError, OSError):
                break
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_INJECT_FAILURE:
                    name = M.enums["MAV_RESULT"][m.result].name.removeprefix("MAV_RESULT_")
                    report["acks"][name] = report["acks"].get(name, 0) + 1
                    report["accepted"] += m.result == M.MAV_RESULT_ACCEPTED


if __name__ == "__main__":
    rep = fuzz_inject()
    print(rep)
    sys.exit(0 if rep["ok"] else 1)
