"""Start the plant and the autopilot as two processes: the one launcher of the tools and the tests.

:class:`SitlPair` runs ``python -m autopilot`` and ``python -m sitl`` (as
:class:`gcs_scripts.flight.processes.Proc`) with their ports wired to each other; it waits until
both say they are up, and always stops both however the caller leaves. ``ports="free"``
(``navig8 fly``, the tests) never collides with a running ground-station setup or another
flight; ``ports="px4"`` (``navig8 sim``) uses the PX4 SITL defaults (4560, 14550, 14540, plus the
instance number) so every tool connects unconfigured.

``--speed max`` means *unpaced*: the plant steps as fast as the lockstep allows. The autopilot
cannot know how fast that is; for its simulator-link-loss window (``--sim-timeout`` vehicle
seconds, i.e. ``--sim-timeout / speed`` wall seconds) it reads ``max`` as a speed of
:data:`autopilot.mavlink.simlink.MAX_SPEED_HINT`. :func:`sim_timeout_for` turns a wall-clock window into the
``--sim-timeout`` to pass.
"""

from __future__ import annotations

import shutil
import signal
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import yaml

from autopilot.mavlink.simlink import MAX_SPEED_HINT
from autopilot.params.store import DEFAULT_VALUES_PATH
from gcs_scripts.flight.processes import PX4_PORTS, START_TIMEOUT_S, Proc, free_udp_port

__all__ = ["SitlPair", "sim_timeout_for"]

def sim_timeout_for(speed: str, wall_window_s: float) -> float:
    """The autopilot's ``--sim-timeout`` [vehicle s] that gives ``wall_window_s`` of wall time at
    ``speed`` ("max" or a real-time factor)."""
    return wall_window_s * (MAX_SPEED_HINT if str(speed) == "max" else float(speed))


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
    bind : the host every socket of both processes binds (``--bind``); default None: theirs,
        127.0.0.1 (this machine only, design.md §6.3). Another host exposes the ports, and each
        process warns on stderr.
    signing_key_file : the autopilot's ``--signing-key-file`` (MAVLink 2 signing on its GCS and
        API links), or None.
    plant, sim_overrides : the plant's ``--plant NAME=VALUE|NAME=xFACTOR`` and ``--sim SECTION.KEY=VALUE``
        (plant-only perturbations, design.md §3.7; the autopilot is started unchanged).
    faults : the plant's ``--fault UNIT[:INSTANCE]=TYPE@T`` specs (design.md §3.9).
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
        bind: str | None = None,
        signing_key_file: Path | None = None,
        plant: Sequence[str] = (),
        sim_overrides: Sequence[str] = (),
        faults: Sequence[str] = (),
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
            *([] if bind is None else ["--bind", bind]),
            *([] if signing_key_file is None else ["--signing-key-file", str(signing_key_file)]),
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
        if bind is not None:
            self.sitl_argv += ["--bind", bind]
        if truth_log is not None:
            self.sitl_argv += ["--truth-log", str(truth_log)]
        if noiseless:
            self.sitl_argv += ["--noiseless"]
        if feedback == "truth":
            self.sitl_argv += ["--precise-truth"]
        if isinstance(plant, str) or isinstance(sim_overrides, str):
            raise ValueError("plant and sim_overrides must be sequences of specs, not one string")
        for spec in plant:
            self.sitl_argv += ["--plant", str(spec)]
        for spec in sim_overrides:
            if "=" not in str(spec):
                raise ValueError(f"sim override {spec!r}: expected section.key=value")
            self.sitl_argv += ["--sim", str(spec)]
        if isinstance(faults, str):
            raise ValueError("faults must be a sequence of specs, not one string")
        for spec in faults:
            self.sitl_argv += ["--fault", str(spec)]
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
