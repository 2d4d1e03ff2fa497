"""Start the plant and the autopilot as two processes: the one launcher of the tools and the tests.

* :func:`free_udp_port` - a UDP port free now, picked *below* the kernel's ephemeral range, so
  that no process binding port 0 is handed it before the child binds it;
  :func:`free_px4_instance` - a PX4 instance number whose ports are all free.
* :class:`Proc` / :func:`start_module` - ``python -m <module> ...`` in its own process group,
  stdout and stderr collected line by line in background threads (:attr:`Proc.lines` is both
  in arrival order), bounded waits for a line (:meth:`Proc.wait_for_line`), and on
  :meth:`Proc.stop` SIGTERM then SIGKILL to the whole group. An ``atexit`` hook stops anything
  left over.
* :class:`SitlPair` - ``python -m autopilot`` and ``python -m sitl`` with their ports wired to
  each other; waits until both say they are up, and always stops both however the caller
  leaves. ``ports="free"`` (``navig8 fly``, the tests) never collides with a running
  ground-station setup or another flight; ``ports="px4"`` (``navig8 sim``) uses the PX4 SITL
  defaults (4560, 14550, 14540, plus the instance number) so every tool connects unconfigured.

``--speed max`` means *unpaced*: the plant steps as fast as the lockstep allows. The autopilot
cannot know how fast that is; for its simulator-link-loss window (``--sim-timeout`` vehicle
seconds, i.e. ``--sim-timeout / speed`` wall seconds) it reads ``max`` as a speed of
:data:`MAX_SPEED_HINT`. :func:`sim_timeout_for` turns a wall-clock window into the
``--sim-timeout`` to pass.
"""

from __future__ import annotations

import atexit
import os
import random
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path

import yaml

from autopilot.params import DEFAULT_VALUES_PATH

__all__ = ["LaunchTimeout", "free_udp_port", "free_px4_instance", "Proc", "start_module", "SitlPair",
           "MAX_SPEED_HINT", "PX4_PORTS", "sim_timeout_for"]

#: The speed the autopilot assumes for ``--speed max`` (unpaced) when it turns its vehicle-time
#: simulator-link timeout into a wall-clock window (``python -m autopilot --speed``).
MAX_SPEED_HINT = 50.0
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


def sim_timeout_for(speed: str, wall_window_s: float) -> float:
    """The autopilot's ``--sim-timeout`` [vehicle s] that gives ``wall_window_s`` of wall time at
    ``speed`` ("max" or a real-time factor)."""
    return wall_window_s * (MAX_SPEED_HINT if str(speed) == "max" else float(speed))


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


class SitlPair:
    """The two processes, wired; a context manager (:meth:`start` on entry, :meth:`stop` on exit).

    Parameters
    ----------
    wind, seed, speed, feedback : passed to the plant / autopilot.
    params_values : dict of parameter overrides for this run, written to a private copy of
        the values file (the user's file is never modified), or None to use ``params_file``
        itself (then edits over MAVLink persist there, as with ``navig8 sim``).
    params_file : the values file (default params/autopilot.yaml).
    ports : "free" (pick free ones) or "px4" (4560, 14550, 14540 defaults, + ``instance``).
    truth_log : CSV path for the plant's ground truth, or None.
    initial : plant start ("ground" or "hover:X,Y,Z").
    echo : print the processes' output, prefixed.
    gcs : send the GCS telemetry stream to 127.0.0.1:14550 (+ instance); False: ``--gcs none``.
    sim_timeout_s : the autopilot's ``--sim-timeout`` [vehicle s]; default: 2 s of wall time at
        ``speed`` (:func:`sim_timeout_for`), so only a stalled machine trips it.
    autopilot_args, sitl_args : extra command-line arguments (after the pair's own, so they win).
    sim_port : the autopilot's simulator port (default: free); ``plant_to_port``: where the
        plant sends (default ``sim_port``; a relay in between listens there).
    cwd : working directory of both processes (default: this one's).
    """

    def __init__(
        self,
        *,
        wind: str = "none",
        seed: int = 1,
        speed: str = "max",
        feedback: str = "ekf",
        params_values: dict[str, float] | None = None,
        params_file: Path | None = None,
        ports: str = "free",
        truth_log: Path | None = None,
        initial: str = "ground",
        echo: bool = False,
        noiseless: bool = False,
        instance: int = 0,
        gcs: bool = True,
        sim_timeout_s: float | None = None,
        autopilot_args: Sequence[str] = (),
        sitl_args: Sequence[str] = (),
        sim_port: int | None = None,
        plant_to_port: int | None = None,
        cwd: Path | None = None,
    ):
        self.tmp = Path(tempfile.mkdtemp(prefix="navig8-"))
        src = Path(params_file) if params_file is not None else DEFAULT_VALUES_PATH
        if params_values is not None:
            self.params_path = self.tmp / "autopilot.yaml"
            if src.exists():
                shutil.copyfile(src, self.params_path)
            values = yaml.safe_load(self.params_path.read_text()) if self.params_path.exists() else None
            values = dict(values or {})
            values.update({k: float(v) for k, v in params_values.items()})
            self.params_path.write_text(yaml.safe_dump(values, sort_keys=True))
        else:
            self.params_path = src
        if ports == "free":
            self.sim_port = free_udp_port() if sim_port is None else int(sim_port)
            self.api_port, self.gcs_port = free_udp_port(), 14550
            binds = ["--gcs-bind", "0", "--api-bind", "0"]
        elif ports == "px4":  # PX4 SITL's ports, shifted by the instance number as PX4 does
            n = int(instance)
            self.sim_port, self.api_port, self.gcs_port = (base + n for base in PX4_PORTS[:3])
            binds = ["--instance", str(n)]
        else:
            raise ValueError(f"ports must be 'free' or 'px4', got {ports!r}")
        self.truth_log = truth_log
        self.cwd = cwd
        if sim_timeout_s is None:
            # lockstep: the plant is silent only while this machine stalls; give it 2 s of wall time
            sim_timeout_s = sim_timeout_for(speed, 2.0)
        py = sys.executable
        self.autopilot_argv = [
            py, "-m", "autopilot",
            "--sim-port", str(self.sim_port),
            "--api", f"127.0.0.1:{self.api_port}",
            "--gcs", f"127.0.0.1:{self.gcs_port}" if gcs else "none",
            *binds,
            "--params", str(self.params_path),
            "--feedback", feedback,
            "--speed", str(speed),
            "--sim-timeout", f"{sim_timeout_s:g}",
            *autopilot_args,
        ]  # fmt: skip
        self.sitl_argv = [
            py, "-m", "sitl",
            "--autopilot", f"127.0.0.1:{self.sim_port if plant_to_port is None else plant_to_port}",
            "--seed", str(seed),
            "--wind", wind,
            "--speed", str(speed),
            "--initial", initial,
        ]  # fmt: skip
        if truth_log is not None:
            self.sitl_argv += ["--truth-log", str(truth_log)]
        if noiseless:
            self.sitl_argv += ["--noiseless"]
        if feedback == "truth":
            self.sitl_argv += ["--precise-truth"]
        self.sitl_argv += list(sitl_args)
        self.echo = echo
        self.procs: list[Proc] = []  # every process started, in order (restarts append)
        self.autopilot: Proc | None = None
        self.sitl: Proc | None = None

    @property
    def api_connect(self) -> str:
        """The pymavlink connection string a script uses to reach the vehicle's API link."""
        return f"udpin:127.0.0.1:{self.api_port}"

    def _spawn(self, name: str, argv: list[str]) -> Proc:
        proc = Proc(argv, cwd=self.cwd, name=name, echo=self.echo)
        self.procs.append(proc)
        return proc

    def start(self, timeout_s: float = START_TIMEOUT_S, together: bool = False) -> SitlPair:
        """Start both; the timeout covers a cold numba cache (the autopilot compiles its
        kernels before it reports ready, ~20 s on a fresh checkout of a loaded machine).
        ``together``: start the plant at once too (it greets the autopilot until it answers), so
        the pair is up in the time of the slower start; else the plant starts once the autopilot
        is ready."""
        try:
            self.start_autopilot(wait=not together, timeout_s=timeout_s)
            self.start_plant(wait=not together, timeout_s=timeout_s)
            if together:
                self.autopilot.wait_for_line(r"ready", timeout_s)
                self.sitl.wait_for_line(r"stepping", timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def start_autopilot(self, wait: bool = True, timeout_s: float = START_TIMEOUT_S) -> Proc:
        """(Re)start the autopilot on the same ports and params file; ``wait``: until it is ready."""
        self.autopilot = self._spawn("autopilot", self.autopilot_argv)
        if wait:
            self.autopilot.wait_for_line(r"ready", timeout_s)
        return self.autopilot

    def start_plant(self, wait: bool = True, args: Sequence[str] = (), timeout_s: float = START_TIMEOUT_S
                    ) -> Proc:
        """(Re)start the plant aimed at the same autopilot port; ``wait``: until it steps."""
        self.sitl = self._spawn("sitl", [*self.sitl_argv, *args])
        if wait:
            self.sitl.wait_for_line(r"stepping", timeout_s)
        return self.sitl

    def stop_plant(self) -> None:
        if self.sitl is not None:
            self.sitl.stop()

    def stop_autopilot(self) -> int | None:
        return None if self.autopilot is None else self.autopilot.stop()

    def alive(self) -> bool:
        return all(p.alive() for p in (self.autopilot, self.sitl) if p is not None)

    def tails(self, n: int = 30) -> str:
        """The last lines of each process (for a failed test's report)."""
        return "\n".join(f"--- {p.name} (exit {p.popen.poll()}) ---\n{p.tail(n)}" for p in self.procs)

    def stop(self) -> None:
        """Stop every process (plant first; both wind down at once) and remove the private files."""
        procs = list(reversed(self.procs))
        for p in procs:
            if p.alive():
                p.signal(signal.SIGTERM)
        for p in procs:
            p.stop()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> SitlPair:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
