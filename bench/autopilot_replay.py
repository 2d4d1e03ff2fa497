"""The autopilot process's CPU per step, in process, free of the other processes' noise.

On a 2-core machine the two-process benchmark (``bench/loop.py``) moves by ±30 % from run to
run, more than most single optimisations give. This tool separates the autopilot from the
plant, the ground station and the scheduler:

1. ``record OUT``: flies the paper path through the real processes as ``bench/loop.py`` does
   (its flight card and default telemetry, ``--duration`` seconds of path, default 40;
   ``--truth``: plus the forwarded truth at 100 Hz, as its ``--truth-log``) with the autopilot
   started under this script, which records every ``recvfrom`` outcome of its three sockets
   (datagram, or "nothing ready") with the number of steps done when it happened, and the
   process configuration;
2. ``replay OUT [--reps N] [--profile FILE]``: builds an :class:`autopilot.app.Autopilot` from
   that configuration and runs its loop on the recorded input: sockets and ``select`` are
   replaced by the recording, ground-station datagrams are delivered no earlier than the step
   at which they arrived, sends are counted. It prints the CPU time per step (best of N) and,
   with ``--profile``, writes a cProfile file of one run.

The replay is warm and alone on its core, so its figure is below the real process's (about 60 %
of it here: a process that sleeps between steps resumes with cold caches); it is a comparison
tool for code changes, run side by side (``PYTHONPATH=OTHER_TREE python bench/autopilot_replay.py
replay OUT``). Wall-clock decisions (heartbeats at 1 Hz wall, a hold's 3 s wall deadline) cannot
be replayed exactly, so the replayed flight is close to, not identical with, the recorded one.

Usage::

    python bench/autopilot_replay.py record /tmp/ap.rec [--duration S]
    python bench/autopilot_replay.py replay /tmp/ap.rec [--reps N] [--profile FILE]
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import pickle
import runpy
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


# --- recording (inside the autopilot process) ----------------------------------------------------

def _serve(out: str, argv: list[str]) -> None:
    """Run ``python -m autopilot argv`` recording its socket input into ``out`` at exit."""
    import atexit

    import autopilot.app as app

    events: list = []  # (socket name, datagram or None, sender, steps done)
    box: dict = {}

    class Recorder:
        def __init__(self, name, sock):
            self._name, self._sock = name, sock

        def recvfrom(self, n):
            try:
                data, addr = self._sock.recvfrom(n)
            except (BlockingIOError, TimeoutError, InterruptedError):
                events.append((self._name, None, None, box["ap"].steps))
                raise
            events.append((self._name, data, addr, box["ap"].steps))
            return data, addr

        def __getattr__(self, name):
            return getattr(self._sock, name)

    init = app.Autopilot.__init__

    def recording_init(self, cfg):
        init(self, cfg)
        box["ap"], box["cfg"], box["params"] = self, cfg, Path(cfg.params_path).read_text()
        self.sim._sock = Recorder("sim", self.sim._sock)
        self.gcs.sock = Recorder("gcs", self.gcs.sock)
        self.api.sock = Recorder("api", self.api.sock)

    app.Autopilot.__init__ = recording_init

    def dump():
        with open(out, "wb") as fh:
            pickle.dump({"cfg": box.get("cfg"), "params": box.get("params"), "events": events}, fh)

    atexit.register(dump)
    sys.argv = ["autopilot", *argv]
    runpy.run_module("autopilot", run_name="__main__", alter_sys=True)


def record(out: Path, duration_s: float, truth: bool = False) -> None:
    """Fly as ``bench/loop.py`` does (its flight card, default telemetry; ``truth``: also the
    forwarded ground truth at 100 Hz, as its ``--truth-log``), recording the autopilot's input."""
    from autopilot.navigation.trajectory import make_trajectory
    from gcs_scripts.client import vehicle as client
    from gcs_scripts.client.streams import TRUTH_STREAM_HZ
    from gcs_scripts.flight.launch import SitlPair
    from gcs_scripts.flight.plan import FlightPlan, fly_case

    pair = SitlPair(wind="none", seed=1, speed="max", feedback="ekf", params_values={}, truth_log=None)
    pair.autopilot_argv[1:3] = [str(Path(__file__).resolve()), "_serve", str(out)]
    plan = FlightPlan()
    trajectory = make_trajectory("paper", (0.0, 0.0, plan.hover_height_m), duration_s=duration_s)
    t0 = time.monotonic()
    with pair:
        v = client.connect(pair.api_connect, timeout_s=60.0, progress=None)
        try:
            if truth:
                v.set_message_interval(client.mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, TRUTH_STREAM_HZ)
            fly_case(v, trajectory, plan, timeout_s=60.0)
        finally:
            v.close()
    print(f"recorded {out} ({time.monotonic() - t0:.1f} s wall)")


# --- replay ---------------------------------------------------------------------------------------

class _Sock:
    """A socket stand-in serving one recorded queue; ``paced``: an entry only once the autopilot
    has done as many steps as when it was recorded."""

    def __init__(self, real, queue, app_box, paced: bool):
        self.real, self.q, self.box, self.paced = real, queue, app_box, paced
        self.sent = 0
        self._timeout = None

    def _held(self) -> bool:
        return self.paced and self.q[0][2] > self.box[0].steps

    def ready(self) -> bool:
        return bool(self.q) and self.q[0][0] is not None and not self._held()

    def recvfrom(self, n):
        if not self.q or self._held():
            raise BlockingIOError
        data, addr, _ = self.q.popleft()
        if data is None:
            raise BlockingIOError
        return data, addr

    def drop_markers(self) -> None:
        while self.q and self.q[0][0] is None and not self._held():
            self.q.popleft()

    def sendto(self, buf, addr):
        self.sent += 1

    def fileno(self):
        return self.real.fileno()

    def settimeout(self, t):
        self._timeout = t

    def setblocking(self, flag):
        self._timeout = None if flag else 0.0

    def gettimeout(self):
        return self._timeout

    def getsockname(self):
        return self.real.getsockname()

    def close(self):
        self.real.close()


def _replay_once(rec: dict, tmp: Path):
    import autopilot.app as app
    import autopilot.loop as loop

    params = tmp / "params.yaml"
    params.write_text(rec["params"])
    c = rec["cfg"]
    cfg = dataclasses.replace(c, params_path=params, persist=False, sim_bind=(c.sim_bind[0], 0),
                              gcs_bind=(c.gcs_bind[0], 0), api_bind=(c.api_bind[0], 0))
    ap = app.Autopilot(cfg)
    box = [ap]
    queues = collections.defaultdict(collections.deque)
    for name, data, addr, steps in rec["events"]:
        queues[name].append((data, addr, steps))
    socks = {"sim": _Sock(ap.sim._sock, queues["sim"], box, False),
             "gcs": _Sock(ap.gcs.sock, queues["gcs"], box, True),
             "api": _Sock(ap.api.sock, queues["api"], box, True)}
    ap.sim._sock, ap.gcs.sock, ap.api.sock = socks["sim"], socks["gcs"], socks["api"]
    by_fd = {s.fileno(): s for s in socks.values()}

    class _Select:
        @staticmethod
        def select(rlist, wlist, xlist, timeout=None):
            ready = [fd for fd in rlist if by_fd[fd].ready()]
            if not ready:
                for fd in rlist:
                    by_fd[fd].drop_markers()
                ready = [fd for fd in rlist if by_fd[fd].ready()]
                if not ready and not any(s.q for s in socks.values()):
                    raise StopIteration
                if not ready and socks["sim"].fileno() not in rlist:
                    ap.gate.give_up()  # a hold with nothing left to come: step on
            return ready, [], []

    real_select = loop.select
    loop.select = _Select
    c0 = time.process_time()
    try:
        while True:
            ap.poll_once(0.0)
    except StopIteration:
        pass
    finally:
        loop.select = real_select
    cpu = time.process_time() - c0
    ap.close()
    return ap.steps, cpu, sum(s.sent for s in socks.values())


def replay(path: Path, reps: int, profile: str | None) -> None:
    rec = pickle.loads(path.read_bytes())
    tmp = Path(tempfile.mkdtemp(prefix="navig8-replay-"))
    try:
        if profile:
            import cProfile

            pr = cProfile.Profile()
            pr.enable()
            steps, cpu, sent = _replay_once(rec, tmp)
            pr.disable()
            pr.dump_stats(profile)
            print(f"profiled {steps} steps ({1e6 * cpu / steps:.0f} µs CPU per step, cProfile): {profile}")
            return
        best = None
        for _ in range(reps):
            steps, cpu, sent = _replay_once(rec, tmp)
            us = 1e6 * cpu / steps
            best = us if best is None else min(best, us)
            print(f"{steps} steps, {us:.1f} µs CPU per step, {sent} datagrams sent")
        print(f"autopilot replay: best {best:.1f} µs CPU per step of {reps}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["_serve"]:
        _serve(argv[1], argv[2:])
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="fly the paper path, recording the autopilot's input")
    r.add_argument("out", type=Path)
    r.add_argument("--duration", type=float, default=40.0, metavar="S", help="path time (default 40 s)")
    r.add_argument("--truth", action="store_true",
                   help="also ask for the forwarded ground truth at 100 Hz (bench/loop.py --truth-log)")
    p = sub.add_parser("replay", help="replay a recording in process")
    p.add_argument("rec", type=Path)
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--profile", metavar="FILE")
    args = ap.parse_args(argv)
    if args.cmd == "record":
        record(args.out, args.duration, args.truth)
    else:
        replay(args.rec, args.reps, args.profile)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
