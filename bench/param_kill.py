"""kill -9 during PARAM_SET bursts: the values file is never corrupt, never loses an acknowledged
value, and a restart leaves no temporary file behind (design.md §6.3).

``python bench/param_kill.py --kills 100`` starts the autopilot alone (the parameter service
runs on the wall clock, no plant needed), sends bursts of PARAM_SET from a ground-station
socket and records every acknowledgement (the PARAM_VALUE echo), SIGKILLs the process at a
random moment of a burst, restarts it on the same values file, and checks:

* the file parses as a YAML mapping of known parameters (``corrupt``);
* every acknowledged value is in the file, or a value sent after it for the same parameter
  (``lost``): an echo goes out only after the atomic write;
* no ``.autopilot.yaml.*.tmp`` is left once the restarted process is up (``temp_files``);
* the file keeps its mode (``mode_changes``).

Writes ``bench/results/param_kill.json``; exits 1 unless all four counts are 0.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import stat
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from pymavlink.dialects.v20 import development as dev

from autopilot.params.store import load_schema
from gcs_scripts.flight.processes import Proc, free_udp_port

OUT = Path(__file__).resolve().parent / "results" / "param_kill.json"
#: Parameters written in the bursts, with values inside their ranges.
NAMES = ("MIS_TAKEOFF_ALT", "MPC_LAND_SPEED", "NI_NN_GAMMA", "NAV_ACC_RAD")


def _start(values: Path, gcs_bind: int) -> Proc:
    proc = Proc([sys.executable, "-m", "autopilot", "--params", str(values), "--sim-port", "0",
                 "--gcs-bind", str(gcs_bind), "--api", "none", "--api-bind", "0", "--gcs", "none"],
                name="autopilot")
    proc.wait_for_line("ready", timeout_s=120)
    return proc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dir", type=Path, default=Path("out/param_kill"))
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    specs = load_schema()
    args.dir.mkdir(parents=True, exist_ok=True)
    values = args.dir / "autopilot.yaml"
    values.write_text("{}\n")
    os.chmod(values, 0o644)
    mode0 = stat.S_IMODE(values.stat().st_mode)
    port = free_udp_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.002)
    enc, dec = dev.MAVLink(None, srcSystem=255, srcComponent=190), dev.MAVLink(None)
    counts = {"kills": 0, "acknowledged": 0, "corrupt": 0, "lost": 0, "temp_files": 0, "mode_changes": 0}
    details: list[str] = []
    acked: dict[str, float] = {}   # the last acknowledged value per name
    # values sent and not yet acknowledged, in order: an echo of one acknowledges it and
    # supersedes those sent before it; those sent after it may be in the file instead
    sent_after: dict[str, list] = {n: [] for n in NAMES}
    proc = _start(values, port)
    t0 = time.monotonic()
    for k in range(args.kills):
        kill_after = rng.randrange(1, 60)
        for _ in range(kill_after):
            name = rng.choice(NAMES)
            s = specs[name]
            v = float(np.float32(rng.uniform(s.min, s.max)))  # what REAL32 carries
            sock.sendto(enc.param_set_encode(1, 1, name.encode(), v, dev.MAV_PARAM_TYPE_REAL32).pack(enc),
                        ("127.0.0.1", port))
            sent_after[name].append(v)
            try:
                data, _ = sock.recvfrom(65535)
                for m in dec.parse_buffer(bytearray(data)) or []:
                    if m.get_type() == "PARAM_VALUE" and m.param_id in sent_after \
                            and m.param_value in sent_after[m.param_id]:
                        pending = sent_after[m.param_id]
                        acked[m.param_id] = m.param_value
                        del pending[:pending.index(m.param_value) + 1]
                        counts["acknowledged"] += 1
            except (TimeoutError, BlockingIOError):
                pass
            except Exception:  # noqa: BLE001
                pass
        proc.signal(signal.SIGKILL)
        proc.wait_exit(10)
        counts["kills"] += 1
        try:
            raw = yaml.safe_load(values.read_text())
            ok = isinstance(raw, dict) and all(n in specs for n in raw)
        except yaml.YAMLError:
            ok, raw = False, None
        if not ok:
            counts["corrupt"] += 1
            details.append(f"kill {k}: corrupt file {values.read_text()[:80]!r}")
            raw = {}
        for name, v in acked.items():
            have = raw.get(name, specs[name].default)
            if abs(have - v) > 1e-6 * max(1.0, abs(v)) and not any(
                    abs(have - w) <= 1e-6 * max(1.0, abs(w)) for w in sent_after[name]):
                counts["lost"] += 1
                details.append(f"kill {k}: {name} acknowledged {v}, file has {have}")
        # what the file holds now is the truth the next round starts from
        acked = {n: float(raw.get(n, specs[n].default)) for n in NAMES}
        sent_after = {n: [] for n in NAMES}
        proc = _start(values, port)
        left = list(values.parent.glob(f".{values.name}.*.tmp"))
        counts["temp_files"] += len(left)
        if stat.S_IMODE(values.stat().st_mode) != mode0:
            counts["mode_changes"] += 1
    proc.stop()
    sock.close()
    result = {**counts, "seconds": round(time.monotonic() - t0, 1), "details": details[:20]}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    failed = counts["corrupt"] + counts["lost"] + counts["temp_files"] + counts["mode_changes"]
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
