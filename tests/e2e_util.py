"""Shared helpers for end-to-end tests: real processes, loopback UDP, guaranteed cleanup.

* :func:`free_udp_port` - a port nobody holds now (bind port 0 and read it back), so parallel
  runs (pytest-xdist) never clash. Better still, let a process bind port 0 itself and read
  the port it prints (``python -m sitl`` prints ``listening on HOST:PORT``).
* :class:`Proc` / :func:`start_module` - start ``python -m sitl ...`` or
  ``python -m autopilot ...`` in its own process group, collect stdout/stderr lines in
  background threads, :meth:`Proc.wait_for_line` with a bounded timeout, and on exit
  SIGTERM then SIGKILL the whole group. An ``atexit`` hook kills anything left over.
* :func:`start_sitl` - the plant aimed at a port, returning the process and its address.
* :class:`UdpPeer` - a test-side MAVLink 2 endpoint on a raw UDP socket with pymavlink's
  parser: ``recv(timeout)``, ``wait_for(type, timeout, predicate)``, ``send(msg, addr)``.

Every wait has a timeout and raises :class:`E2ETimeout` with what was seen last.

Typical use::

    with UdpPeer() as peer, start_module("sitl", ["--autopilot", f"127.0.0.1:{peer.port}",
                                                  "--duration", "2"]) as sitl:
        sitl.wait_for_line(r"listening on")
        hb, addr = peer.wait_for("HEARTBEAT", timeout_s=5)
"""

from __future__ import annotations

import atexit
import os
import random
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.hil_codec import WireParser, new_parser, pack, parse_datagram

__all__ = ["E2ETimeout", "REPO_ROOT", "free_udp_port", "Proc", "start_module", "start_sitl", "UdpPeer",
           "SimRelay", "AutopilotSitl", "free_static_udp_port", "PAIR_SIM_TIMEOUT_S", "PAIR_STALL_TIMEOUT_S"]

REPO_ROOT = Path(__file__).resolve().parent.parent
#: Default bounds [s]: process start-up line, graceful stop before SIGKILL.
START_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 5.0

_live: set[Proc] = set()


class E2ETimeout(AssertionError):
    """A bounded wait ran out (an AssertionError, so pytest reports it as a failure)."""


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port free right now on ``host`` (the kernel's pick for port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class Proc:
    """A child process in its own process group, with line capture (use :func:`start_module`)."""

    def __init__(self, argv: Sequence[str], env: dict | None = None, cwd: Path | None = None) -> None:
        self.argv = list(argv)
        full_env = dict(os.environ)
        full_env["PYTHONUNBUFFERED"] = "1"
        if env:
            full_env.update(env)
        self.popen = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      stdin=subprocess.DEVNULL, cwd=str(cwd or REPO_ROOT), env=full_env,
                                      text=True, bufsize=1, start_new_session=True)
        self.stdout_lines: list[str] = []
        self.stderr_lines: list[str] = []
        self._cond = threading.Condition()
        self._threads = [threading.Thread(target=self._pump, args=(self.popen.stdout, self.stdout_lines),
                                          daemon=True),
                         threading.Thread(target=self._pump, args=(self.popen.stderr, self.stderr_lines),
                                          daemon=True)]
        for t in self._threads:
            t.start()
        _live.add(self)

    def _pump(self, stream, sink: list[str]) -> None:
        for line in stream:
            with self._cond:
                sink.append(line.rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    # --- waiting ------------------------------------------------------------------------------
    def wait_for_line(self, pattern: str, timeout_s: float = START_TIMEOUT_S, stream: str = "stdout",
                      start: int = 0) -> re.Match:
        """First line of ``stream`` (from index ``start``) matching the regex ``pattern``."""
        rx = re.compile(pattern)
        lines = self.stdout_lines if stream == "stdout" else self.stderr_lines
        deadline = time.monotonic() + timeout_s
        i = start
        with self._cond:
            while True:
                while i < len(lines):
                    m = rx.search(lines[i])
                    if m:
                        return m
                    i += 1
                left = deadline - time.monotonic()
                ended = self.popen.poll() is not None and not any(t.is_alive() for t in self._threads)
                if left <= 0 or ended:
                    raise E2ETimeout(f"no line matching {pattern!r} within {timeout_s} s "
                                     f"(exit code {self.popen.poll()}); {self.tail()}")
                self._cond.wait(min(left, 0.1))

    def wait_exit(self, timeout_s: float) -> int:
        """Wait for the process to end on its own; its exit code."""
        try:
            rc = self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise E2ETimeout(f"process still running after {timeout_s} s; {self.tail()}") from None
        for t in self._threads:
            t.join(STOP_TIMEOUT_S)
        return rc

    def tail(self, n: int = 15) -> str:
        with self._cond:
            out, err = self.stdout_lines[-n:], self.stderr_lines[-n:]
        return "stdout tail:\n  " + "\n  ".join(out) + "\nstderr tail:\n  " + "\n  ".join(err)

    @property
    def stdout(self) -> str:
        with self._cond:
            return "\n".join(self.stdout_lines)

    @property
    def stderr(self) -> str:
        with self._cond:
            return "\n".join(self.stderr_lines)

    # --- stopping -----------------------------------------------------------------------------
    def signal(self, sig: int) -> None:
        """Send ``sig`` to the process group (no-op if it is gone)."""
        try:
            os.killpg(self.popen.pid, sig)
        except (ProcessLookupError, PermissionError):
            pass

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """SIGTERM the group, wait, SIGKILL if needed; the exit code."""
        if self.popen.poll() is None:
            self.signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.popen.wait(timeout_s)
        self.signal(signal.SIGKILL)  # stragglers of the group, if any
        for t in self._threads:
            t.join(STOP_TIMEOUT_S)
        _live.discard(self)
        return self.popen.returncode

    def __enter__(self) -> Proc:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def start_module(module: str, args: Sequence[str] = (), env: dict | None = None,
                 cwd: Path | None = None) -> Proc:
    """Start ``python -m <module> <args>`` with this interpreter (e.g. "sitl", "autopilot")."""
    return Proc([sys.executable, "-m", module, *args], env=env, cwd=cwd)


def start_sitl(autopilot_port: int, args: Sequence[str] = (), host: str = "127.0.0.1",
               timeout_s: float = START_TIMEOUT_S) -> tuple[Proc, tuple[str, int]]:
    """Start ``python -m sitl --autopilot host:autopilot_port <args>`` on an ephemeral port of
    its own; return the process and the plant's address (read from its "listening on" line).
    Use the process as a context manager (or call ``stop()``) to clean up."""
    proc = start_module("sitl", ["--autopilot", f"{host}:{autopilot_port}", *args])
    try:
        port = int(proc.wait_for_line(r"listening on \S+:(\d+)", timeout_s).group(1))
    except BaseException:
        proc.stop()
        raise
    return proc, (host, port)


@atexit.register
def _kill_leftovers() -> None:
    for p in list(_live):
        p.stop(1.0)


class UdpPeer:
    """A MAVLink 2 endpoint on a UDP socket bound to ``host:port`` (port 0 = ephemeral)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, sysid: int = 1, compid: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.mav = new_parser(sysid, compid)
        self._rx = WireParser(new_parser(sysid, compid))
        self.bad_packets = 0
        self._pending: list[tuple[mavlink.MAVLink_message, tuple[str, int]]] = []

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def recv(self, timeout_s: float) -> tuple[mavlink.MAVLink_message, tuple[str, int]] | None:
        """The next message and its sender, or None after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while not self._pending:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.sock.settimeout(left)
            try:
                data, addr = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                return None
            msgs, bad = self._rx.parse(data)
            self.bad_packets += bad
            self._pending.extend((m, addr) for m in msgs)
        return self._pending.pop(0)

    def wait_for(self, msg_type: str, timeout_s: float,
                 predicate: Callable[[mavlink.MAVLink_message], bool] | None = None
                 ) -> tuple[mavlink.MAVLink_message, tuple[str, int]]:
        """The first message of ``msg_type`` (and passing ``predicate``); others are dropped."""
        deadline = time.monotonic() + timeout_s
        last = None
        while True:
            got = self.recv(max(0.0, deadline - time.monotonic()))
            if got is None:
                raise E2ETimeout(f"no {msg_type} within {timeout_s} s (last message: {last})")
            last = got[0].get_type()
            if last == msg_type and (predicate is None or predicate(got[0])):
                return got

    def send(self, msg: mavlink.MAVLink_message, addr: tuple[str, int]) -> None:
        self.sock.sendto(pack(self.mav, msg), addr)

    def send_raw(self, data: bytes, addr: tuple[str, int]) -> None:
        self.sock.sendto(data, addr)

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> UdpPeer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --- the autopilot and the plant as a pair, for the autopilot end-to-end tests -------------------
#: Simulator-link silence the autopilot counts as link loss [vehicle s]; with ``--speed max``
#: (a speed hint of 50) this is 0.5 s of wall time, well above any scheduling hiccup of a loaded
#: machine, so only a plant that really stopped trips it.
PAIR_SIM_TIMEOUT_S = 25.0
#: Wall seconds without vehicle-time progress before a pair's wait gives up.
PAIR_STALL_TIMEOUT_S = 60.0


#: Lowest port :func:`free_static_udp_port` picks from: above the MAVLink defaults (4560, 14540,
#: 14550, 18570 and their instance offsets), which other runs send to.
STATIC_PORT_MIN = 20000


def free_static_udp_port(host: str = "127.0.0.1") -> int:
    """A free UDP port *below* the kernel's ephemeral range, picked at random.

    A port from :func:`free_udp_port` is handed to a process that binds it seconds later (after
    its imports); meanwhile any process binding port 0 may be given the same port. The kernel
    never hands out ports below ``ip_local_port_range``, so a port from there stays free
    unless another test picks the very same one at random (about 1 in 12 000).
    """
    try:
        lo = int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        lo = 32768
    rng = random.SystemRandom()
    for _ in range(100):
        port = rng.randrange(STATIC_PORT_MIN, max(lo, STATIC_PORT_MIN + 1000))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind((host, port))
            except OSError:
                continue
            return port
    return free_udp_port(host)


class SimRelay:
    """A UDP relay between the plant and the autopilot's simulator port, in a thread.

    The plant is aimed at :attr:`port`; datagrams from the plant go to the autopilot with the
    message types in :attr:`drop` removed (e.g. ``{"VISION_POSITION_ESTIMATE"}``: the position
    fix disappears), everything from the autopilot goes back to the plant unchanged.
    """

    def __init__(self, autopilot_addr: tuple[str, int], host: str = "127.0.0.1") -> None:
        self.autopilot_addr = autopilot_addr
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.sock.settimeout(0.05)
        self.drop: set[str] = set()
        self.dropped = 0
        self._plant: tuple[str, int] | None = None
        self._mav = new_parser(1, 1)
        self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def _filtered(self, data: bytes) -> bytes:
        drop = self.drop
        if not drop:
            return data
        msgs, _bad = parse_datagram(self._mav, data)
        kept = [m for m in msgs if m.get_type() not in drop]
        self.dropped += len(msgs) - len(kept)
        return b"".join(bytes(m.get_msgbuf()) for m in kept)

    def _run(self) -> None:
        while self._running:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError, ConnectionResetError):
                continue
            except OSError:
                return
            try:
                if addr == self.autopilot_addr:
                    if self._plant is not None:
                        self.sock.sendto(data, self._plant)
                else:
                    self._plant = addr
                    out = self._filtered(data)
                    if out:
                        self.sock.sendto(out, self.autopilot_addr)
            except OSError:
                continue

    def close(self) -> None:
        self._running = False
        self._thread.join(STOP_TIMEOUT_S)
        self.sock.close()


class AutopilotSitl:
    """``python -m autopilot`` and ``python -m sitl`` wired on free loopback ports.

    Both processes start at once (the plant greets the autopilot until it answers), so a pair
    is up in the time of the slower start. The autopilot loads and persists ``params_path``;
    telemetry goes to the API port only (``--gcs none``), where :meth:`connect` listens.
    :meth:`stop` (also the context-manager exit) always stops everything.

    Parameters
    ----------
    params_path : the autopilot's values YAML (created as an empty mapping if missing).
    autopilot_args, sitl_args : extra command-line arguments of each process.
    relay : put a :class:`SimRelay` between the plant and the autopilot (:attr:`relay`).
    """

    def __init__(self, params_path: Path, *, autopilot_args: Sequence[str] = (),
                 sitl_args: Sequence[str] = (), relay: bool = False) -> None:
        self.params_path = Path(params_path)
        if not self.params_path.exists():
            self.params_path.write_text("{}\n")
        self.sim_port = free_static_udp_port()
        self.api_port = free_static_udp_port()
        self.autopilot_args = list(autopilot_args)
        self.sitl_args = list(sitl_args)
        self.relay = SimRelay(("127.0.0.1", self.sim_port)) if relay else None
        self.autopilot: Proc | None = None
        self.sitl: Proc | None = None

    @property
    def api_connect(self) -> str:
        """The pymavlink connection string of the API link."""
        return f"udpin:127.0.0.1:{self.api_port}"

    def _autopilot_argv(self) -> list[str]:
        return ["--sim-port", str(self.sim_port), "--gcs", "none", "--gcs-bind", "0",
                "--api", f"127.0.0.1:{self.api_port}", "--api-bind", "0",
                "--params", str(self.params_path), "--speed", "max",
                "--sim-timeout", str(PAIR_SIM_TIMEOUT_S), *self.autopilot_args]

    def _sitl_argv(self) -> list[str]:
        port = self.relay.port if self.relay is not None else self.sim_port
        return ["--autopilot", f"127.0.0.1:{port}", "--speed", "max", "--wind", "none", "--seed", "1",
                *self.sitl_args]

    def start(self) -> AutopilotSitl:
        try:
            self.start_autopilot(wait=False)
            self.start_plant(wait=False)
            self.autopilot.wait_for_line(r"ready")
            self.sitl.wait_for_line(r"stepping")
        except BaseException:
            self.stop()
            raise
        return self

    def start_autopilot(self, wait: bool = True) -> Proc:
        """(Re)start the autopilot process on the same ports and params file."""
        self.autopilot = start_module("autopilot", self._autopilot_argv())
        if wait:
            self.autopilot.wait_for_line(r"ready")
        return self.autopilot

    def start_plant(self, wait: bool = True, args: Sequence[str] = ()) -> Proc:
        """(Re)start the plant aimed at the same autopilot port; ``wait``: until it steps."""
        self.sitl = start_module("sitl", [*self._sitl_argv(), *args])
        if wait:
            self.sitl.wait_for_line(r"stepping")
        return self.sitl

    def stop_plant(self) -> None:
        if self.sitl is not None:
            self.sitl.stop()

    def stop_autopilot(self) -> int | None:
        return None if self.autopilot is None else self.autopilot.stop()

    def connect(self, timeout_s: float = 20.0, ready: bool = True):
        """A :class:`gcs_scripts.client.vehicle.Vehicle` on the API link (silent progress).

        ``ready``: also wait until SYS_STATUS reports the pre-arm checks healthy (estimator
        aligned and converged), so a flight card can arm at once. The vehicle clock may stall
        for a while at the start (the plant's first physics call loads its compiled kernel,
        seconds on a loaded machine): waits give up only after :data:`PAIR_STALL_TIMEOUT_S`
        wall seconds without vehicle-time progress.
        """
        from gcs_scripts.client import vehicle as client

        v = client.connect(self.api_connect, timeout_s=timeout_s, progress=None)
        v.stall_timeout_s = PAIR_STALL_TIMEOUT_S
        if ready:
            prearm = client.mavlink.MAV_SYS_STATUS_PREARM_CHECK
            v.wait(lambda: v.latest("SYS_STATUS"),
                   lambda m: bool(m.onboard_control_sensors_health & prearm),
                   timeout_s=timeout_s, description="pre-arm checks healthy")
        return v

    def tails(self) -> str:
        out = []
        for name, p in (("autopilot", self.autopilot), ("sitl", self.sitl)):
            if p is not None:
                out.append(f"--- {name} (exit {p.popen.poll()}) ---\n{p.tail(30)}")
        return "\n".join(out)

    def stop(self) -> None:
        procs = [p for p in (self.sitl, self.autopilot) if p is not None]
        for p in procs:  # both wind down at once
            if p.popen.poll() is None:
                p.signal(signal.SIGTERM)
        for p in procs:
            p.stop()
        if self.relay is not None:
            self.relay.close()

    def __enter__(self) -> AutopilotSitl:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
