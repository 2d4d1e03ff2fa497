"""Start the plant and the autopilot as two processes (``navig8 fly CASE``, ``navig8 sim``).

:class:`SitlPair` launches ``python -m autopilot`` and ``python -m sitl`` with the ports
wired to each other, waits until both say they are up, and always stops both (process
groups, SIGTERM then SIGKILL) however the caller leaves. ``navig8 fly`` picks free ports so
it never collides with a running ground-station setup or another flight; ``navig8 sim``
uses the PX4 SITL defaults (4560, 14550, 14540) so every tool connects unconfigured.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from autopilot.airframe import ConfigError
from autopilot.params import DEFAULT_VALUES_PATH, ParamError
from gcs_scripts.analysis import scoring
from gcs_scripts.analysis.flight_record import from_inprocess
from gcs_scripts.analysis.plots import write_all
from gcs_scripts.cli import parse_overrides
from gcs_scripts.flight.cases import run_case
from gcs_scripts.flight.inprocess import fly_in_process
from gcs_scripts.flight.plan import FlightPlan

__all__ = ["SitlPair", "free_udp_port", "fly_udp", "fly_in_process_cmd", "run_sim", "report"]


def free_udp_port() -> int:
    """A UDP port free right now on 127.0.0.1 (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class _Proc:
    name: str
    popen: subprocess.Popen
    lines: list[str] = field(default_factory=list)

    def pump(self, echo: bool) -> None:
        for line in self.popen.stdout:
            self.lines.append(line.rstrip("\n"))
            if echo:
                print(f"[{self.name}] {line}", end="", flush=True)

    def wait_for(self, text: str, timeout_s: float) -> None:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if any(text in ln for ln in self.lines):
                return
            if self.popen.poll() is not None:
                break
            time.sleep(0.02)
        tail = "\n".join(self.lines[-10:])
        raise RuntimeError(f"{self.name} did not report '{text}' within {timeout_s:g} s:\n{tail}")

    def stop(self, timeout_s: float = 5.0) -> None:
        if self.popen.poll() is not None:
            return
        try:
            os.killpg(self.popen.pid, signal.SIGTERM)
            self.popen.wait(timeout=timeout_s)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(self.popen.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.popen.wait(timeout=timeout_s)


class SitlPair:
    """The two processes, wired; a context manager.

    Parameters
    ----------
    wind, seed, speed, feedback : passed to the plant / autopilot.
    params_values : dict of parameter overrides for this run, written to a private copy of
        the values file (the user's file is never modified), or None to use ``params_file``
        itself (then edits over MAVLink persist there, as with ``navig8 sim``).
    params_file : the values file (default params/autopilot.yaml).
    ports : "free" (pick free ones) or "px4" (4560, 14550, 14540 defaults).
    truth_log : CSV path for the plant's ground truth, or None.
    initial : plant start ("ground" or "hover:X,Y,Z").
    echo : print the processes' output, prefixed.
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
            self.sim_port, self.api_port, self.gcs_port = free_udp_port(), free_udp_port(), 14550
            binds = ["--gcs-bind", "0", "--api-bind", "0"]
        elif ports == "px4":  # PX4 SITL's ports, shifted by the instance number as PX4 does
            n = int(instance)
            self.sim_port, self.api_port, self.gcs_port = 4560 + n, 14540 + n, 14550 + n
            binds = ["--instance", str(n)]
        else:
            raise ValueError(f"ports must be 'free' or 'px4', got {ports!r}")
        self.truth_log = truth_log
        py = sys.executable
        self.autopilot_argv = [
            py,
            "-m",
            "autopilot",
            "--sim-port",
            str(self.sim_port),
            "--api",
            f"127.0.0.1:{self.api_port}",
            "--gcs",
            f"127.0.0.1:{self.gcs_port}",
            *binds,
            "--params",
            str(self.params_path),
            "--feedback",
            feedback,
            "--speed",
            str(speed),
            # lockstep: the plant is silent only while this machine stalls; the autopilot's wall
            # window is --sim-timeout / speed (max = 50x: 40 ms by default), so give it 2 s wall
            "--sim-timeout",
            f"{2.0 * (50.0 if str(speed) == 'max' else float(speed)):g}",
        ]
        self.sitl_argv = [
            py,
            "-m",
            "sitl",
            "--autopilot",
            f"127.0.0.1:{self.sim_port}",
            "--seed",
            str(seed),
            "--wind",
            wind,
            "--speed",
            str(speed),
            "--initial",
            initial,
        ]
        if truth_log is not None:
            self.sitl_argv += ["--truth-log", str(truth_log)]
        if noiseless:
            self.sitl_argv += ["--noiseless"]
        if feedback == "truth":
            self.sitl_argv += ["--precise-truth"]
        self.echo = echo
        self.procs: list[_Proc] = []

    @property
    def api_connect(self) -> str:
        """The pymavlink connection string a script uses to reach the vehicle's API link."""
        return f"udpin:127.0.0.1:{self.api_port}"

    def _spawn(self, name: str, argv: list[str]) -> _Proc:
        p = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
        )
        proc = _Proc(name, p)
        threading.Thread(target=proc.pump, args=(self.echo,), daemon=True).start()
        self.procs.append(proc)
        return proc

    def start(self, timeout_s: float = 120.0) -> SitlPair:
        """Start both; the timeout covers a cold numba cache (the autopilot compiles its
        kernels before it reports ready, ~20 s on a fresh checkout of a loaded machine)."""
        try:
            ap = self._spawn("autopilot", self.autopilot_argv)
            ap.wait_for("ready", timeout_s)
            pl = self._spawn("sitl", self.sitl_argv)
            pl.wait_for("stepping", timeout_s)
        except BaseException:
            self.stop()
            raise
        return self

    def alive(self) -> bool:
        return all(p.popen.poll() is None for p in self.procs)

    def stop(self) -> None:
        for p in reversed(self.procs):
            p.stop()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> SitlPair:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def fly_udp(args) -> int:
    """``navig8 fly CASE``: the pair, the case's ground-station script over UDP, the report."""
    overrides = parse_overrides(args.set)
    out_dir = Path("out")
    out_dir.mkdir(exist_ok=True)
    truth = Path(tempfile.mkdtemp(prefix="navig8-truth-")) / "truth.csv"
    pair = SitlPair(
        wind=args.wind,
        seed=args.seed,
        speed=args.speed,
        feedback=args.feedback,
        params_values=overrides,
        params_file=args.params,
        truth_log=truth,
    )
    try:
        with pair:
            res = run_case(
                args.case,
                connect_str=pair.api_connect,
                timeout_s=args.timeout,
                plan=FlightPlan(),
                truth_csv=str(truth),
                feedback=args.feedback,
                wind=args.wind,
                seed=args.seed,
                duration_s=args.duration,
                progress=None,
            )
    except RuntimeError as exc:
        print(f"navig8: {exc}", file=sys.stderr)
        return 1
    finally:
        shutil.rmtree(truth.parent, ignore_errors=True)
    if res.truth_source != "truth-csv":
        print(
            f"navig8: warning: scored against {res.truth_source}, not the plant's truth log", file=sys.stderr
        )
    return report(
        args,
        res.record,
        "udp",
        res.record.duration_s,
        res.wall_time_s,
        int(res.json.get("saturated_steps", 0)),
    )


def report(args, record, transport: str, sim_time_s: float, wall_time_s: float, saturated: int) -> int:
    """Print the RMSE table of a ``navig8 fly`` flight, write its result JSON and (unless
    ``--no-plots``) the plots."""
    score = scoring.score_flight(record)
    label = f"{transport}/{args.feedback}"
    print(f"navig8 fly {args.case}: wind={args.wind} feedback={args.feedback} seed={args.seed} "
          f"transport={transport}; {sim_time_s:.1f} s simulated in {wall_time_s:.1f} s "
          f"({sim_time_s / max(wall_time_s, 1e-9):.1f}x real time)")
    print(scoring.format_table(score, label=label))
    out = args.json or Path("out") / f"{args.case}-{transport}.json"
    rec = scoring.result_json(case=args.case, transport=transport, feedback=args.feedback, wind=args.wind,
                              seed=args.seed, sim_time_s=sim_time_s, wall_time_s=wall_time_s, score=score,
                              saturated_steps=saturated)
    scoring.write_json(out, rec)
    print(f"result JSON: {out}")
    if not args.no_plots:
        paths = write_all(record, args.plots)
        print(f"plots: {len(paths)} PNGs in {args.plots}/")
    return 0


def fly_in_process_cmd(args) -> int:
    """``navig8 fly CASE --in-process``: plant and flight core in one loop, then the report."""
    try:
        res = fly_in_process(args.case, wind=args.wind, feedback=args.feedback, seed=args.seed,
                             duration_s=args.duration, params_path=args.params or DEFAULT_VALUES_PATH,
                             param_overrides=parse_overrides(args.set))
    except (ConfigError, ParamError) as exc:
        print(f"navig8: {exc}", file=sys.stderr)
        return 2
    record = from_inprocess(res)
    sat = int(res.saturated.sum())
    return report(args, record, "in-process", res.sim_time_s, res.wall_time_s, sat)


def run_sim(args) -> int:
    """``navig8 sim``: the pair on PX4's default ports, paced, until Ctrl-C."""
    pair = SitlPair(
        wind=args.wind,
        seed=args.seed,
        speed=args.speed,
        params_values=None,
        params_file=args.params,
        ports="px4",
        echo=True,
        instance=args.instance,
    )
    stop = {"flag": False}

    def _stop(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    try:
        pair.start()
        print(
            "navig8 sim: running (Ctrl-C stops). Connect:\n"
            f"  QGroundControl: automatic on UDP {pair.gcs_port}\n"
            f"  MAVProxy:       mavproxy.py --master=udpin:0.0.0.0:{pair.gcs_port}\n"
            f"  MAVSDK:         System().connect(system_address='udpin://0.0.0.0:{pair.api_port}')\n"
            f"  pymavlink:      mavutil.mavlink_connection('udpin:0.0.0.0:{pair.api_port}')",
            flush=True,
        )
        while not stop["flag"] and pair.alive():
            time.sleep(0.2)
    except RuntimeError as exc:
        print(f"navig8 sim: {exc}", file=sys.stderr)
        return 1
    finally:
        pair.stop()
    print("navig8 sim: stopped", flush=True)
    return 0
