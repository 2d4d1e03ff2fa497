"""Child processes and free ports for the launcher (:mod:`gcs_scripts.flight.launch`) and the tests.

* :func:`free_udp_port` - a UDP port free now, picked *below* the kernel's ephemeral range, so
  that no process binding port 0 is handed it before the child binds it;
  :func:`free_px4_instance` - a PX4 instance number whose ports are all free.
* :class:`Proc` / :func:`start_module` - ``python -m <module> ...`` in its own process group,
  stdout and stderr collected line by line in background threads (:attr:`Proc.lines` is both
  in arrival order), bounded waits for a line (:meth:`Proc.wait_for_line`), and on
  :meth:`Proc.stop` SIGTERM then SIGKILL to the whole group. An ``atexit`` hook stops anything
  left over.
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
from collections.abc import Sequence
from pathlib import Path

__all__ = ["LaunchTimeout", "free_udp_port", "free_px4_instance", "PX4_PORTS", "Proc", "start_module",
           "START_TIMEOUT_S", "STOP_TIMEOUT_S"]

#: Default bounds [s]: a process's start-up line; a graceful stop before SIGKILL.
START_TIMEOUT_S = 120.0
STOP_TIMEOUT_S = 5.0
#: Lowest port :func:`free_udp_port` picks from: above the MAVLink defaults (4560, 14540, 14550,
#: 18570 and their instance offsets), which other runs send to.
STATIC_PORT_MIN = 20000

_live: set[Proc] = set()


class LaunchTimeout(RuntimeError):
    """A bounded wait for a process ran out (the message has the process's last lines)."""


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A free UDP port *below* the kernel's ephemeral range, picked at random.

    A port the kernel picks for port 0 is handed to a process that binds it seconds later (after
    its imports); meanwhile any process binding port 0 may be given the same port. The kernel
    never hands out ports below ``ip_local_port_range``, so a port from there stays free unless
    another run picks the very same one at random (about 1 in 12 000). Falls back to the
    kernel's pick if no such port is free.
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
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


#: PX4 SITL's UDP ports of instance 0 (simulator, API destination, GCS destination, API local,
#: GCS local); instance N adds N to each.
PX4_PORTS = (4560, 14540, 14550, 14580, 18570)


def free_px4_instance(lo: int = 1, hi: int = 200, host: str = "127.0.0.1") -> int:
    """An instance number N in [lo, hi] whose PX4 ports (:data:`PX4_PORTS` + N) are all free now,
    picked at random (so parallel runs pick different ones)."""
    rng = random.SystemRandom()
    for n in rng.sample(range(lo, hi + 1), hi - lo + 1):
        socks = []
        try:
            for base in PX4_PORTS:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind((host, base + n))
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
        return n
    raise RuntimeError(f"no PX4 instance in [{lo}, {hi}] has all its ports free")


class Proc:
    """A child process in its own process group, with line capture (see :func:`start_module`).

    ``name`` labels its output; ``echo`` prints every line as ``[name] line`` as it arrives.
    """

    def __init__(self, argv: Sequence[str], env: dict | None = None, cwd: Path | None = None,
                 name: str = "", echo: bool = False) -> None:
        self.argv = list(argv)
        self.name = name or Path(self.argv[0]).name
        self.echo = echo
        full_env = dict(os.environ)
        full_env["PYTHONUNBUFFERED"] = "1"
        if env:
            full_env.update(env)
        self.popen = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      stdin=subprocess.DEVNULL, cwd=None if cwd is None else str(cwd),
                                      env=full_env, text=True, bufsize=1, start_new_session=True)
        self.stdout_lines: list[str] = []
        self.stderr_lines: list[str] = []
        self.lines: list[str] = []  # both streams, in arrival order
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
            text = line.rstrip("\n")
            with self._cond:
                sink.append(text)
                self.lines.append(text)
                self._cond.notify_all()
            if self.echo:
                print(f"[{self.name}] {text}", flush=True)
        with self._cond:
            self._cond.notify_all()

    # --- waiting ------------------------------------------------------------------------------
    def wait_for_line(self, pattern: str, timeout_s: float = START_TIMEOUT_S, stream: str = "stdout",
                      start: int = 0) -> re.Match:
        """First line of ``stream`` (from index ``start``) matching the regex ``pattern``;
        :class:`LaunchTimeout` if none within ``timeout_s`` or the process ended."""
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
                    raise LaunchTimeout(f"{self.name}: no line matching {pattern!r} within {timeout_s:g} s "
                                        f"(exit code {self.popen.poll()}); {self.tail()}")
                self._cond.wait(min(left, 0.1))

    def wait_exit(self, timeout_s: float) -> int:
        """Wait for the process to end on its own; its exit code."""
        try:
            rc = self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise LaunchTimeout(f"{self.name}: still running after {timeout_s} s; {self.tail()}") from None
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

    def alive(self) -> bool:
        return self.popen.poll() is None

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


def start_module(module: str, args: Sequence[str] = (), env: dict | None = None, cwd: Path | None = None,
                 name: str = "", echo: bool = False) -> Proc:
    """Start ``python -m <module> <args>`` with this interpreter (e.g. "sitl", "autopilot")."""
    return Proc([sys.executable, "-m", module, *args], env=env, cwd=cwd, name=name or module, echo=echo)


@atexit.register
def _kill_leftovers() -> None:
    for p in list(_live):
        p.stop(1.0)
