"""Shared helpers for end-to-end tests: real processes, loopback UDP, guaranteed cleanup.

The processes are started by the project's one launcher, :mod:`gcs_scripts.flight.launch` and
:mod:`gcs_scripts.flight.processes` (free ports below the ephemeral range, process groups, bounded
waits, SIGTERM then SIGKILL, an ``atexit`` hook for anything left over). Here, on top of it:

* :func:`start_module` - ``python -m sitl ...`` or ``python -m autopilot ...`` from the
  repository root (:func:`gcs_scripts.flight.processes.start_module`).
* :func:`start_sitl` - the plant aimed at a port, returning the process and its address.
* :class:`UdpPeer` - a test-side MAVLink 2 endpoint on a raw UDP socket with pymavlink's
  parser: ``recv(timeout)``, ``wait_for(type, timeout, predicate)``, ``send(msg, addr)``.
* :class:`SimRelay` - a UDP relay between the plant and the autopilot that can drop messages.
* :class:`AutopilotSitl` - the launcher's :class:`~gcs_scripts.flight.launch.SitlPair` as the
  autopilot tests want it (no GCS stream, a lenient link-loss window, an optional relay, a
  ready-to-arm :meth:`AutopilotSitl.connect`).

Every wait has a timeout and raises :class:`E2ETimeout` (UdpPeer) or
:class:`gcs_scripts.flight.processes.LaunchTimeout` (processes) with what was seen last.

Typical use::

    with UdpPeer() as peer, start_module("sitl", ["--autopilot", f"127.0.0.1:{peer.port}",
                                                  "--duration", "2"]) as sitl:
        sitl.wait_for_line(r"listening on")
        hb, addr = peer.wait_for("HEARTBEAT", timeout_s=5)
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.framing import WireParser, new_parser, pack, parse_datagram
from gcs_scripts.client import vehicle as client
from gcs_scripts.flight import processes
from gcs_scripts.flight.launch import SitlPair
from gcs_scripts.flight.processes import START_TIMEOUT_S, STOP_TIMEOUT_S, Proc, free_udp_port

__all__ = ["E2ETimeout", "REPO_ROOT", "start_module", "start_sitl", "UdpPeer", "SimRelay", "AutopilotSitl",
           "PAIR_SIM_TIMEOUT_S", "PAIR_STALL_TIMEOUT_S"]

REPO_ROOT = Path(__file__).resolve().parent.parent


class E2ETimeout(AssertionError):
    """A bounded wait ran out (an AssertionError, so pytest reports it as a failure)."""


def start_module(module: str, args: Sequence[str] = (), env: dict | None = None,
                 cwd: Path | None = None) -> Proc:
    """Start ``python -m <module> <args>`` with this interpreter (e.g. "sitl", "autopilot"),
    in the repository root unless ``cwd`` is given."""
    return processes.start_module(module, args, env=env, cwd=cwd or REPO_ROOT)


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
#: Simulator-link silence the autopilot counts as link loss [vehicle s]; with ``--speed max`` (read
#: as a speed of :data:`autopilot.mavlink.simlink.MAX_SPEED_HINT`) this is 0.5 s of wall time, well
#: above any scheduling hiccup of a loaded machine, so only a plant that really stopped trips it.
PAIR_SIM_TIMEOUT_S = 25.0
#: Wall seconds without vehicle-time progress before a pair's wait gives up.
PAIR_STALL_TIMEOUT_S = 60.0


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

    def inject(self, data: bytes) -> None:
        """Send ``data`` to the autopilot from the relay's socket: the plant's own address as the
        autopilot sees it (a glitch between the two processes)."""
        self.sock.sendto(data, self.autopilot_addr)

    def close(self) -> None:
        self._running = False
        self._thread.join(STOP_TIMEOUT_S)
        self.sock.close()


class AutopilotSitl(SitlPair):
    """``python -m autopilot`` and ``python -m sitl`` wired on free loopback ports (a
    :class:`~gcs_scripts.flight.launch.SitlPair` started with ``together=True``).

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
        params_path = Path(params_path)
        if not params_path.exists():
            params_path.write_text("{}\n")
        sim_port = free_udp_port()
        self.relay = SimRelay(("127.0.0.1", sim_port)) if relay else None
        super().__init__(params_file=params_path, params_values=None, speed="max", wind="none", seed=1,
                         gcs=False, sim_timeout_s=PAIR_SIM_TIMEOUT_S, autopilot_args=autopilot_args,
                         sitl_args=sitl_args, sim_port=sim_port,
                         plant_to_port=None if self.relay is None else self.relay.port, cwd=REPO_ROOT)

    def start(self) -> AutopilotSitl:
        super().start(together=True)
        return self

    def connect(self, timeout_s: float = 20.0, ready: bool = True, signing_key: bytes | None = None):
        """A :class:`gcs_scripts.client.vehicle.Vehicle` on the API link (silent progress).

        ``ready``: also wait until SYS_STATUS reports the pre-arm checks healthy (estimator
        aligned and converged), so a flight card can arm at once. The vehicle clock may stall
        for a while at the start (the plant's first physics call loads its compiled kernel,
        seconds on a loaded machine): waits give up only after :data:`PAIR_STALL_TIMEOUT_S`
        wall seconds without vehicle-time progress.
        """
        v = client.connect(self.api_connect, timeout_s=timeout_s, progress=None, signing_key=signing_key)
        v.stall_timeout_s = PAIR_STALL_TIMEOUT_S
        if ready:
            prearm = client.mavlink.MAV_SYS_STATUS_PREARM_CHECK
            v.wait(lambda: v.latest("SYS_STATUS"),
                   lambda m: bool(m.onboard_control_sensors_health & prearm),
                   timeout_s=timeout_s, description="pre-arm checks healthy")
        return v

    def stop(self) -> None:
        super().stop()
        if self.relay is not None:
            self.relay.close()

    def __enter__(self) -> AutopilotSitl:
        return self.start()
