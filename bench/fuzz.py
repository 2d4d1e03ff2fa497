"""Fuzz bench: hostile MAVLink on every autopilot port, against the real processes (design.md §6.3).

``python bench/fuzz.py`` starts the pair (``SitlPair``, free ports, loopback) and sends, per
port, ``--packets`` datagrams (at ``--rate`` per second) from :mod:`bench.fuzzgen` (valid
frames of every handled message type with hostile field values, broken frames, random bytes;
deterministic per seed) from several source sockets:

* ``gcs`` and ``api``: the two ground-station links, the vehicle on the ground, disarmed;
* ``hil``: the simulator port, from a foreign source, while the vehicle hovers at 2 m.

Every ``--probe-every`` packets a health probe asks for a parameter (PARAM_REQUEST_READ) and
waits up to 1 s of wall time for its PARAM_VALUE; after each port every parameter is read back.
Before each probe the telemetry queued on the probe's socket since the last one is dropped
unparsed (a ground station reads its socket all the time; parsing 0.2 s of backlog first was
the bench's delay, not the vehicle's). Each probe's wall-clock latency is recorded
(``latency_ms``: median, p99, max per port, as the bench read the answer; an unanswered probe
counts as 1 s), and the same at the wire (``wire_latency_ms``: the kernel's arrival stamp of the
answer, SO_TIMESTAMPNS, minus the request's send time; the bench's own scheduling left out).
Counted per port and written to ``bench/results/fuzz.json``:

* ``crashes``: the autopilot or the plant process ended;
* ``hangs``: probes not answered within 1 s;
* ``bad_states``: parameters non-finite or out of their schema range afterwards, an arming or
  mode change nobody asked for (the fuzzer leaves out the commands and messages that change
  them when valid: ``fuzzgen.STATE_COMMANDS``, SET_MODE, SETUP_SIGNING), and, on the HIL port, the hovering
  vehicle off its hold by more than 0.3 m.

``--repeat N`` runs the whole sweep N times (the JSON keeps each run and, under ``ports``, the
worst of them per port); ``--load N`` runs N CPU-hog processes beside it (busy loops the bench
starts and stops, each ending by itself after the bench's bound), standing for a loaded CI
machine. One run of the defaults takes about 2 minutes (three ports of 20 s of fuzz plus the
start of a pair and the hover each); the machine's load average is recorded before and after.

``--flight`` adds the paper flight (150 s path, paper wind, EKF) over the API link with the
GCS port fuzzed throughout: it must finish and beat paper Table 4 (``flight`` in the JSON).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import statistics
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fuzzgen import GCS_MESSAGES, HIL_MESSAGES, STATE_COMMANDS, Fuzzer  # noqa: E402
from pymavlink.dialects.v20 import development as dev  # noqa: E402

from autopilot.params.store import load_schema  # noqa: E402
from gcs_scripts.analysis.scoring import PAPER_TABLE4_RMSE  # noqa: E402
from gcs_scripts.client.vehicle import connect  # noqa: E402
from gcs_scripts.flight.cases import run_case  # noqa: E402
from gcs_scripts.flight.launch import SitlPair  # noqa: E402
from gcs_scripts.flight.plan import FlightPlan  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "fuzz.json"
PROBE_TIMEOUT_S = 1.0
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux; Python names it from 3.x on some builds
_CMSG_SPACE = socket.CMSG_SPACE(16)  # one struct timespec
#: Message types whose valid forms change the mode, the arming or the signing key: left out of the fuzz.
STATEFUL_MESSAGES = ("SET_MODE", "SETUP_SIGNING")
SOURCES = 8  # sending sockets per port (peers)
#: Left out of the fuzz during the flight as well: valid, they are instructions to fly.
FLIGHT_COMMANDING = STATEFUL_MESSAGES + ("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET")


class Probe:
    """A ground-station peer that asks for one parameter and waits for the answer."""

    def __init__(self, port: int):
        self.addr = ("127.0.0.1", port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        # the kernel stamps each datagram on arrival: the answer's latency is measured at the
        # wire, not when this (busy, fuzzing) process gets round to reading it
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.enc = dev.MAVLink(None, srcSystem=255, srcComponent=190)
        self.dec = dev.MAVLink(None)
        self.heartbeat = None
        self.arrival: float | None = None

    def _recv(self) -> tuple[bytes, float | None]:
        """One datagram and its kernel arrival time (CLOCK_REALTIME [s]; None if not stamped)."""
        data, anc, _, _ = self.sock.recvmsg(65535, _CMSG_SPACE)
        for level, kind, payload in anc:
            if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(payload) >= 16:
                sec, nsec = struct.unpack("qq", payload[:16])
                return data, sec + 1e-9 * nsec
        return data, None

    def discard_backlog(self) -> int:
        """Drop what queued on the socket since the last read (telemetry), unparsed: a ground
        station reads its socket continuously; the probe does not between probes, and parsing
        that backlog is not the vehicle's latency. Returns the number of datagrams dropped."""
        self.sock.setblocking(False)
        n = 0
        try:
            while True:
                self.sock.recv(65535)
                n += 1
        except (BlockingIOError, InterruptedError):
            pass
        finally:
            self.sock.settimeout(0.05)
        return n

    def _drain(self, want: str | None, deadline: float) -> list:
        """Messages of type ``want`` from the first datagram that has any (all of them: a
        datagram carries several), or [] at ``deadline``; notes the vehicle's HEARTBEAT and,
        in :attr:`arrival`, the kernel arrival time of the datagram returned."""
        while time.monotonic() < deadline:
            try:
                data, self.arrival = self._recv()
            except (TimeoutError, BlockingIOError):
                continue
            try:
                msgs = self.dec.parse_buffer(bytearray(data)) or []
            except Exception:  # noqa: BLE001 - a probe reads whatever comes
                continue
            found = []
            for m in msgs:
                if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                    self.heartbeat = m
                if want is not None and m.get_type() == want:
                    found.append(m)
            if found:
                return found
        return []

    def ask(self, name: str = "MIS_TAKEOFF_ALT") -> tuple[float, float] | None:
        """A PARAM_REQUEST_READ's answer time, or None if not answered within PROBE_TIMEOUT_S:
        (when this process read it [s], its own scheduling under load included; at the wire:
        the answer's kernel arrival − the request's send [s], the vehicle's part of it)."""
        self.discard_backlog()
        self.sock.sendto(self.enc.heartbeat_encode(6, 8, 0, 0, 4, 3).pack(self.enc), self.addr)
        req = self.enc.param_request_read_encode(1, 1, name.encode(), -1).pack(self.enc)
        t0, t0_real = time.monotonic(), time.time()
        self.sock.sendto(req, self.addr)
        deadline = t0 + PROBE_TIMEOUT_S
        while time.monotonic() < deadline:
            if any(m.param_id == name for m in self._drain("PARAM_VALUE", deadline)):
                read_s = time.monotonic() - t0
                wire_s = read_s if self.arrival is None else min(read_s, max(0.0, self.arrival - t0_real))
                return read_s, wire_s
        return None

    def read_all(self, n_expected: int, timeout_s: float = 10.0) -> dict[str, float]:
        self.sock.sendto(self.enc.param_request_list_encode(1, 1).pack(self.enc), self.addr)
        got: dict[str, float] = {}
        deadline = time.monotonic() + timeout_s
        while len(got) < n_expected and time.monotonic() < deadline:
            for m in self._drain("PARAM_VALUE", min(deadline, time.monotonic() + 0.5)):
                got[m.param_id] = m.param_value
        return got

    def state(self):
        self._drain(None, time.monotonic() + 0.3)
        hb = self.heartbeat
        return None if hb is None else (bool(hb.base_mode & dev.MAV_MODE_FLAG_SAFETY_ARMED), hb.custom_mode)

    def close(self):
        self.sock.close()


def _bound_ports(pair: SitlPair) -> dict[str, int]:
    """The autopilot's GCS and API link ports, as it printed them."""
    out = {}
    for link in ("GCS", "API"):
        m = pair.autopilot.wait_for_line(rf"{link} link: udp [^ ]*?:(\d+) ")
        out[link.lower()] = int(m.group(1))
    return out


def _bad_params(values: dict[str, float], specs) -> list[str]:
    bad = [n for n in specs if n not in values]
    for n, v in values.items():
        s = specs.get(n)
        if s is None or not math.isfinite(v) or not (s.min - 1e-6 * abs(s.min) - 1e-9 <= v
                                                       <= s.max + 1e-6 * abs(s.max) + 1e-9):
            bad.append(n)
    return bad


def fuzz_port(pair, port: str, target_port: int, probe: Probe, specs, *, packets: int, seed: int,
              probe_every: int, hil: bool, rate: float, hold=None) -> dict:
    messages = HIL_MESSAGES if hil else tuple(m for m in GCS_MESSAGES if m not in STATEFUL_MESSAGES)
    fz = Fuzzer(seed, messages, exclude_commands=STATE_COMMANDS,
                param_ids=None if hil else SAFE_PARAM_IDS)
    socks = []
    for _ in range(SOURCES):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        socks.append(s)
    state0 = probe.state()
    report = {"packets": 0, "crashes": 0, "hangs": 0, "bad_states": 0, "bad_details": []}
    latencies: list[float] = []  # per probe, read by the bench [s]; unanswered: PROBE_TIMEOUT_S
    wire_latencies: list[float] = []  # the same probes at the wire (kernel arrival stamps) [s]
    t0 = time.monotonic()
    try:
        for k in range(packets):
            if k % 100 == 0:  # paced, so that the autopilot reads what it is sent
                ahead = t0 + k / rate - time.monotonic()
                if ahead > 0:
                    time.sleep(ahead)
            try:
                socks[k % SOURCES].sendto(fz.datagram(), ("127.0.0.1", target_port))
            except OSError:  # e.g. ENOBUFS under a flood: the packet is not sent
                continue
            report["packets"] += 1
            if (k + 1) % probe_every == 0:
                if not (pair.autopilot.alive() and pair.sitl.alive()):
                    report["crashes"] += 1
                    break
                answered = probe.ask()
                if answered is None:
                    report["hangs"] += 1
                latencies.append(PROBE_TIMEOUT_S if answered is None else answered[0])
                wire_latencies.append(PROBE_TIMEOUT_S if answered is None else answered[1])
    finally:
        for s in socks:
            s.close()
    report["seconds"] = round(time.monotonic() - t0, 1)
    report["latency_ms"] = latency_summary(latencies)
    report["wire_latency_ms"] = latency_summary(wire_latencies)
    alive = pair.autopilot.alive() and pair.sitl.alive()
    if not alive and report["crashes"] == 0:
        report["crashes"] += 1
    if alive:
        values = probe.read_all(len(specs))
        bad = _bad_params(values, specs)
        if bad:
            report["bad_states"] += 1
            report["bad_details"].append(f"parameters missing, non-finite or out of range: {bad[:10]}")
        state1 = probe.state()
        if state0 is not None and state1 != state0:
            report["bad_states"] += 1
            report["bad_details"].append(f"arming/mode changed: {state0} -> {state1}")
        if hold is not None:
            off = hold()
            if off is None or off > 0.3:
                report["bad_states"] += 1
                report["bad_details"].append(f"off the hover hold by {off} m")
    return report


def latency_summary(latencies_s: list[float]) -> dict:
    """``latency_ms``: the probes' median, p99 (nearest rank) and max [ms], and their number."""
    if not latencies_s:
        return {"probes": 0, "median": None, "p99": None, "max": None}
    xs = sorted(latencies_s)
    p99 = xs[min(len(xs) - 1, math.ceil(0.99 * len(xs)) - 1)]
    return {"probes": len(xs), "median": round(1e3 * statistics.median(xs), 2),
            "p99": round(1e3 * p99, 2), "max": round(1e3 * xs[-1], 2)}


class CpuLoad:
    """``n`` CPU-hog processes (a busy loop each, standing for a loaded CI machine), started and
    stopped by this bench; each also ends by itself after ``max_s``, so none can outlive it."""

    def __init__(self, n: int, max_s: float):
        code = f"import time\nend = time.monotonic() + {max_s!r}\nwhile time.monotonic() < end:\n    pass\n"
        self.procs = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]

    def stop(self) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()


#: Names that are no parameter (a valid PARAM_SET changes a flight legitimately: the fuzzed flight
#: writes only these).
JUNK_PARAM_IDS = (b"NO_SUCH_PARAM", b"", b"\xff\xfe", b"ni_filt_hz", b"NI_FILT_HZZ", b"\x00NI_FILT_HZ")
#: Parameter names the fuzzer may write over the GCS/API ports in the disarmed runs: anything
#: but the failsafe and geofence actions and limits (a valid change there is a real command).
SAFE_PARAM_IDS = (b"NI_FILT_HZ", b"MIS_TAKEOFF_ALT", b"SR_TRUTH", b"NI_NN_GAMMA", b"EKF_FIX_GATE",
                  b"MPC_LAND_SPEED", *JUNK_PARAM_IDS)


def fly_under_fuzz(args, out_dir: Path) -> dict:
    """The paper path, paper wind, EKF, flown over the API link while the GCS port is fuzzed
    the whole flight: it must finish and beat paper Table 4 in every axis."""
    truth = out_dir / "fuzz-flight-truth.csv"
    stop = threading.Event()
    sent = [0]
    pair = SitlPair(wind="paper", seed=1, speed="max", feedback="ekf", params_values={}, truth_log=truth)
    with pair:
        gcs_port = _bound_ports(pair)["gcs"]

        def hammer():
            # what would be a real instruction to the flying vehicle when valid (a mode, a
            # parameter, a setpoint stream: the script owns the stream) stays out
            fz = Fuzzer(args.seed, tuple(m for m in GCS_MESSAGES if m not in FLIGHT_COMMANDING),
                        exclude_commands=STATE_COMMANDS, param_ids=JUNK_PARAM_IDS)
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                t0 = time.monotonic()
                while not stop.is_set():
                    for _ in range(100):
                        try:
                            s.sendto(fz.datagram(), ("127.0.0.1", gcs_port))
                            sent[0] += 1
                        except OSError:
                            pass
                    ahead = t0 + sent[0] / args.rate - time.monotonic()
                    if ahead > 0:
                        time.sleep(ahead)

        th = threading.Thread(target=hammer, daemon=True)
        th.start()
        try:
            result = run_case("paper", connect_str=pair.api_connect, timeout_s=120.0, plan=FlightPlan(),
                              truth_csv=str(truth), progress=None)
        finally:
            stop.set()
            th.join(5)
    rmse = {k: float(v) for k, v in result.score.rmse.items()}
    return {"packets": sent[0], "rmse": rmse, "table4": PAPER_TABLE4_RMSE,
            "beats_table4": all(rmse[k] < PAPER_TABLE4_RMSE[k] for k in PAPER_TABLE4_RMSE)}


def fuzz_ports(args, specs) -> dict[str, dict]:
    """One run: each port of ``args.ports`` fuzzed on a fresh pair; the report per port."""
    ports: dict[str, dict] = {}
    for i, name in enumerate(args.ports.split(",")):
        name = name.strip()
        # a fresh pair for each port: what one port's fuzz left cannot spill into the next
        with SitlPair(wind="none", seed=1, speed="max", feedback="ekf", params_values={}) as pair:
            bound = _bound_ports(pair)
            bound["hil"] = pair.sim_port
            probe_port = bound["gcs"] if name != "gcs" else bound["api"]
            probe = Probe(probe_port)
            hold = None
            if name == "hil":
                v = connect(pair.api_connect, timeout_s=30, progress=None)
                prearm = dev.MAV_SYS_STATUS_PREARM_CHECK  # the estimator aligned and converged
                v.wait(lambda v=v: v.latest("SYS_STATUS"),
                       lambda m, prearm=prearm: bool(m.onboard_control_sensors_health & prearm),
                       timeout_s=60, description="pre-arm checks healthy")
                v.arm()
                v.takeoff(2.0)
                v.wait_altitude(1.9, 2.1, hold_s=2.0, timeout_s=60)
                ref = v.position_ned()

                def hold(v=v, ref=ref):
                    v.pump(0.5)
                    p = v.position_ned()
                    return None if p is None else float(math.dist(p, ref))
            print(f"fuzzing {name} port {bound[name]} with {args.packets} packets ...", flush=True)
            rep = fuzz_port(pair, name, bound[name], probe, specs, packets=args.packets,
                            seed=args.seed * 100 + i, probe_every=args.probe_every, hil=name == "hil",
                            rate=args.rate, hold=hold)
            probe.close()
        print(f"  {name}: {rep}", flush=True)
        ports[name] = rep
    return ports


def worst_of(runs: list[dict[str, dict]]) -> dict[str, dict]:
    """Per port, the worst of the runs: the largest counts and latencies (and the runs' details)."""
    out: dict[str, dict] = {}
    for run in runs:
        for name, rep in run.items():
            w = out.setdefault(name, {"runs": 0, "packets": 0, "crashes": 0, "hangs": 0, "bad_states": 0,
                                      "bad_details": [], "latency_ms": {}, "wire_latency_ms": {}})
            w["runs"] += 1
            w["packets"] = max(w["packets"], rep["packets"])
            for k in ("crashes", "hangs", "bad_states"):
                w[k] = max(w[k], rep[k])
            w["bad_details"] += rep["bad_details"]
            for which in ("latency_ms", "wire_latency_ms"):
                for k, v in rep.get(which, {}).items():
                    if v is not None and (w[which].get(k) is None or v > w[which][k]):
                        w[which][k] = v
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packets", type=int, default=100_000, help="datagrams per port (default 100000)")
    ap.add_argument("--ports", default="gcs,api,hil", help="which ports, comma-separated")
    ap.add_argument("--probe-every", type=int, default=1000)
    ap.add_argument("--rate", type=float, default=5000.0, help="datagrams per second (default 5000)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1, help="runs in a row (the JSON has each and the worst)")
    ap.add_argument("--load", type=int, default=0,
                    help="CPU-hog processes to run beside the bench (a loaded CI machine)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--flight", action="store_true",
                    help="also fly the 150 s paper path while the GCS port is fuzzed")
    ap.add_argument("--inject", type=int, default=0, metavar="N",
                    help="also N hostile MAV_CMD_INJECT_FAILURE on the GCS and API links "
                         "(bench/fuzz_inject.py)")
    args = ap.parse_args(argv)
    if args.repeat < 1 or args.load < 0:
        ap.error("--repeat must be >= 1 and --load >= 0")
    specs = load_schema()
    result = {"packets_per_port": args.packets, "seed": args.seed, "repeat": args.repeat, "load": args.load,
              "loadavg_before": [round(x, 2) for x in os.getloadavg()], "runs": [], "ports": {}}
    # bounded: every hog ends by itself well after the bench could (a port takes about
    # packets / rate + 30 s; the flight 150 s of vehicle time)
    n_ports = len(args.ports.split(","))
    hog_s = args.repeat * n_ports * (args.packets / args.rate + 120.0) + (300.0 if args.flight else 0.0)
    load = CpuLoad(args.load, hog_s)
    t0 = time.monotonic()
    try:
        for k in range(args.repeat):
            if args.repeat > 1:
                print(f"run {k + 1} of {args.repeat}", flush=True)
            result["runs"].append(fuzz_ports(args, specs))
        result["ports"] = worst_of(result["runs"])
        if args.flight:
            print("flying the paper path while the GCS port is fuzzed ...", flush=True)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            result["flight"] = fly_under_fuzz(args, args.out.parent)
            print(f"  flight: {result['flight']}", flush=True)
        if args.inject:  # failure injection with SYS_FAILURE_EN = 0: always denied, never relayed
            from fuzz_inject import fuzz_inject

            result["inject"] = fuzz_inject(args.inject, args.seed)
            print(f"  inject: {result['inject']}", flush=True)
    finally:
        load.stop()
    result["seconds"] = round(time.monotonic() - t0, 1)
    result["loadavg_after"] = [round(x, 2) for x in os.getloadavg()]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for name, w in result["ports"].items():
        print(f"worst of {w['runs']} run(s), {name}: crashes {w['crashes']}, hangs {w['hangs']}, "
              f"bad states {w['bad_states']}, probe latency ms {w['latency_ms']} "
              f"(at the wire: {w['wire_latency_ms']})")
    print(f"wrote {args.out} ({result['seconds']} s)")
    bad = sum(r["crashes"] + r["hangs"] + r["bad_states"] for r in result["ports"].values())
    if args.flight and not result["flight"]["beats_table4"]:
        bad += 1
    if args.inject and not result["inject"]["ok"]:
        bad += 1
    return 0 if bad == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
